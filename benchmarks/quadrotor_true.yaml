# RobustMP's quadrotor (examples/systems/quadrotor.yaml) on RobustMP's own
# box |roll|, |pitch| <= pi/3, thrust in [g/2, 2 g], with the TRUE sin and
# cos: NOT proved (benchmarks/README.md, "Quadrotor (9 states)").
# * Fit degree 8 is needed: the Jacobian remainder's D_norm over the B-perp
#   rows is 3.67 at degree 4, 0.195 at 6, 0.033 at 7 and 0.0050 at 8, and
#   the rate-shift margin is D_norm^2 alpha2 / (2 s).
# * With W(t, r, p) of degree 2 the condition then has degree 10, and its
#   top-degree part is linear in the thrust t (b(r, p) t): multipliers of
#   degree 2 cannot cancel it, so the a priori analysis forces W's
#   (t, r, p)-dependent blocks to vanish and the program is infeasible at
#   once (Gram blocks [6, 18, 18], seconds). Multipliers of degree 8 are
#   refused (estimated 3.3 TB); a multiplier of degree 8 in (r, p) for the
#   thrust generator alone gives Gram blocks 122, 90, 90, 58 and did not
#   solve in 20 minutes (7.8 GB).
# * A constant W (the shipped example) has a condition of the fits' degree;
#   at pi/6 with fit degree 4 it is infeasible at lambda 0.5, condition 100.
# RobustMP reports lambda 1.29 with condition number <= 150 for a W(t, r, p)
# of degree 4 and polynomial stand-ins of sin and cos, never proved.
name: quadrotor
states: [px, py, pz, vx, vy, vz, t, r, p]
inputs: [u_t, u_r, u_p]
parameters: {g: 9.8066}
fit_degree: 8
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
    r: [-pi/3, pi/3]
    p: [-pi/3, pi/3]
metric:
  degree: 2
  depends_on: [t, r, p]
  form: bperp
  lambda: 0.5
  eps: 0.1
  max_condition: 500
  objective: feasibility
  multiplier_degree: 2
  extensions: {remainder: {rate_shift: 0.02}}
solver: {name: clarabel}
