# The 2-state TubeMPC example of StanfordASL RobustMP (TubeMPC/Metric):
#   x1' = -x1 + 2 x2,  x2' = -3 x1 + 4 x2 - 0.25 x2^3 + u,  B = (0.5, -2)',
# on the box |x| <= 5, W and rho of degree 4, lambda = 1.742857, and the
# disturbance entering through the input channel, Bw = B. RobustMP computes
# its tube constants on a grid after the solve; here extension `tube`
# proves them (docs/tubes.md): beta with Bw' W^-1 Bw <= beta I, kappa with
# rho^2 B' W^-1 B <= kappa I, and bounds of diag W, and objective `tube`
# minimises the tube radius sqrt(alpha2 beta) / lambda per unit w_max.
name: tube_mpc
description: RobustMP TubeMPC 2-state system with a certified disturbance tube
states: [x1, x2]
inputs: [u]
dynamics:
  x1: -x1 + 2*x2
  x2: -3*x1 + 4*x2 - 0.25*x2**3
input_matrix: [[0.5], [-2]]
disturbance_matrix: [[0.5], [-2]]
domain:
  box: {x1: [-5, 5], x2: [-5, 5]}
metric:
  degree: 4
  form: rho
  rho_degree: 4
  lambda: 1.742857
  eps: 1.0e-3
  objective: condition
  multiplier_degree: 4
  extensions:
    tube: {}
solver: {name: clarabel, max_iter: 500}
simulation:
  x0: [[2.0, -1.0], [-1.5, 1.0]]
  horizon: 5.0
