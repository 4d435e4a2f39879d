# The planar VTOL of RobustMP (StanfordASL/RobustMP, PVTOL/Metric/
# CCM_PVTOL_Opt.m; Singh, Landry, Majumdar, Slotine, Pavone, "Robust online
# motion planning via contraction theory and convex optimization", ICRA
# 2017) with the TRUE sin and cos. States: positions x, z, roll phi, body
# velocities vx, vz, roll rate phidot; two thrusters (mass m, inertia J,
# arm len). RobustMP searches W(phi, vx) of degree 4 in the B-perp form at
# lambda 0.83 with condition number 132.8 for Chebyshev stand-ins of sin and
# cos without remainder bounds; here the fits carry rigorous remainders and
# the condition a matching margin (extension remainder), so a proof holds
# for the true model. x and z enter neither f nor W; the box bounds them
# only because the remainder enclosures need a box. RobustMP's target 0.83 /
# 132.8 is NOT proved (Clarabel: NumericalError; at 0.83 the program looks
# infeasible up to condition 200); the same model is proved at lambda 0.7
# with condition <= 200 in examples/systems/pvtol.yaml. See
# benchmarks/README.md, "Trigonometric models".
name: pvtol_true
states: [x, z, phi, vx, vz, phidot]
inputs: [u1, u2]
parameters: {m: 0.486, J: 0.00383, len: 0.25, g: 9.81}
fit_degree: 6
dynamics:
  x: vx*cos(phi) - vz*sin(phi)
  z: vx*sin(phi) + vz*cos(phi)
  phi: phidot
  vx: phidot*vz - g*sin(phi)
  vz: -phidot*vx - g*cos(phi)
  phidot: 0
input_matrix:
  - [0, 0]
  - [0, 0]
  - [0, 0]
  - [0, 0]
  - [1/m, 1/m]
  - [len/J, -len/J]
domain:
  box:
    x: [-5, 5]
    z: [-5, 5]
    phi: [-pi/3, pi/3]
    vx: [-2, 2]
    vz: [-1, 1]
    phidot: [-pi/3, pi/3]
metric:
  degree: 4
  depends_on: [phi, vx]
  form: bperp
  lambda: 0.83
  eps: 0.05
  max_condition: 132.8
  objective: feasibility
  # Young's inequality for the Jacobian remainder: the fit's condition at
  # lambda + 0.01 with margin D_norm^2 alpha2 / 0.02 = 0.032 instead of
  # 2 D_norm alpha2 = 0.58 (docs/certificate.md, extension remainder).
  extensions: {remainder: {rate_shift: 0.01}}
solver: {name: clarabel}
