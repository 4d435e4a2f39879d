# The planar VTOL of RobustMP (StanfordASL/RobustMP, PVTOL/Metric/
# CCM_PVTOL_Opt.m; Singh, Landry, Majumdar, Slotine, Pavone, "Robust online
# motion planning via contraction theory and convex optimization", ICRA
# 2017) with the TRUE sin and cos, PROVED: `sosccm synth` finds and the
# independent verifier proves a CCM for the true model at lambda 0.7 with
# condition number <= 200 (about 2 minutes on 2 cores, 0.9 GB).
# States: positions x, z, roll phi, body velocities vx, vz, roll rate phidot;
# two thrusters (mass m, inertia J, arm len). W(phi, vx) of degree 4, B-perp
# form (so the runtime uses the min-norm controller), eps 0.05, on the
# issue's box. sin and cos are replaced by Chebyshev fits of degree 6 whose
# remainders are enclosed rigorously; the condition carries the matching
# margin (extension remainder). RobustMP reports lambda 0.83 with
# condition 132.8 for an unproved polynomial stand-in; at 0.83 this
# formulation needs a larger condition number (benchmarks/README.md,
# "Trigonometric models"). x and z enter neither f nor W; the box bounds
# them only because the remainder enclosures need a box.
name: pvtol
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
  lambda: 0.7
  eps: 0.05
  max_condition: 200
  objective: feasibility
  # Young's inequality for the Jacobian remainder: the fit's condition is
  # proved at lambda + 0.01 with margin D_norm^2 alpha2 / 0.02 = 0.048
  # instead of 2 D_norm alpha2 = 0.88 (docs/certificate.md, extension
  # remainder); the claim is lambda = 0.7 for the true model.
  extensions: {remainder: {rate_shift: 0.01}}
solver: {name: clarabel}
