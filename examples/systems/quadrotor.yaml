# The 9-state quadrotor of RobustMP (StanfordASL/RobustMP, Quadrotor/Metric/
# CCM_QUAD_Opt.m; Singh, Majumdar, Slotine, Pavone, ICRA 2017 / IJRR 2019)
# with the TRUE sin and cos, PROVED on a reduced attitude box: `sosccm
# synth` finds and the independent verifier proves a CCM for the true model
# at RobustMP's lambda 1.29 with condition number <= 150 for roll and pitch
# in [-pi/12, pi/12] and RobustMP's thrust range [g/2, 2 g] (24 s on 2
# cores at a load average of 3.7, 0.37 GB). NOT proved on RobustMP's box
# |roll|, |pitch| <= pi/3: there the fits need degree 8 (D_norm 0.195 at
# degree 6, charged as D_norm^2 alpha2 / (2 s)); with a metric of degree 2
# the condition then has degree 10, its top-degree part is linear in the
# thrust and needs multipliers of degree 8 in (r, p), a program that did
# not solve in 20 minutes; a constant W is infeasible there, and at pi/9
# already at 1.29 / 150 (benchmarks/README.md, "Quadrotor (9 states)";
# benchmarks/quadrotor_true.yaml).
# RobustMP reports lambda 1.29 with condition number <= 150 for a W(t, r, p)
# of degree 4 and polynomial stand-ins of sin and cos, never proved.
# States: position p, velocity v, mass-normalised thrust t, roll r, pitch p;
# inputs: the rates of t, r, p (B = [0; I3]). v' = g e3 - t b(r, p) with
# b = (sin p, -cos p sin r, cos p cos r). W is constant (degree 0): on this
# box a constant metric is enough, and its condition has the degree of the
# fits (4), which multipliers of degree 2 match. B-perp form, so the runtime
# uses the min-norm controller. Positions and velocities enter neither the
# condition nor W; the box bounds them only because the remainder
# enclosures need a box (velocities: RobustMP's [-1.5, 1.5]).
name: quadrotor
states: [px, py, pz, vx, vy, vz, t, r, p]
inputs: [u_t, u_r, u_p]
parameters: {g: 9.8066}
fit_degree: 4
dynamics:
  px: vx
  py: vy
  pz: vz
  vx: -t*sin(p)
  vy: t*cos(p)*sin(r)
  vz: g - t*cos(p)*cos(r)
  t: 0
  r: 0
  p: 0
input_matrix:
  - [0, 0, 0]
  - [0, 0, 0]
  - [0, 0, 0]
  - [0, 0, 0]
  - [0, 0, 0]
  - [0, 0, 0]
  - [1, 0, 0]
  - [0, 1, 0]
  - [0, 0, 1]
domain:
  box:
    px: [-5, 5]
    py: [-5, 5]
    pz: [-5, 5]
    vx: [-1.5, 1.5]
    vy: [-1.5, 1.5]
    vz: [-1.5, 1.5]
    t: [g/2, 2*g]
    r: [-pi/12, pi/12]
    p: [-pi/12, pi/12]
metric:
  degree: 0
  form: bperp
  lambda: 1.29
  eps: 0.1
  max_condition: 150
  objective: feasibility
  # Young's inequality for the Jacobian remainder: the fit's condition is
  # proved at lambda + 0.05 with margin D_norm^2 alpha2 / 0.1 = 0.45 instead
  # of 2 D_norm alpha2 = 5.2 (docs/certificate.md, extension remainder); the
  # claim is lambda = 1.29 for the true model.
  extensions: {remainder: {rate_shift: 0.05}}
solver: {name: clarabel}
