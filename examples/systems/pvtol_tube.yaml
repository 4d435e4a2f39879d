# PVTOL of RobustMP with the TRUE sin and cos (benchmarks/pvtol_true.yaml at
# lambda 0.6, condition 250, rate shift 0.02: proved) and its body-axis
# disturbance Bw = (0, 0, 0, cos phi, -sin phi, 0) (RobustMP's PVTOL tube),
# fitted at degree 4 on the box with rigorous remainders (docs/tubes.md). The
# form is bperp (run by the min-norm law): the certificate proves the
# disturbance gain beta and the W-diagonal bounds s_i, hence the tube, and
# claims no control bound (no rho). Measured: benchmarks/README.md.
name: pvtol_tube
states: [x, z, phi, vx, vz, phidot]
inputs: [u1, u2]
parameters: {m: 0.486, J: 0.00383, len: 0.25, g: 9.81}
fit_degree: 6
disturbance_fit_degree: 4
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
disturbance_matrix: [[0], [0], [0], ["cos(phi)"], ["-sin(phi)"], [0]]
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
  lambda: 0.6
  eps: 0.05
  max_condition: 250
  objective: feasibility
  # Young's inequality for the Jacobian remainder: the fit's condition at
  # lambda + 0.01 with margin D_norm^2 alpha2 / 0.02 = 0.032 instead of
  # 2 D_norm alpha2 = 0.58 (docs/certificate.md, extension remainder).
  extensions: {remainder: {rate_shift: 0.02}, tube: {}}
solver: {name: clarabel}
