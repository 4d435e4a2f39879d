# Torque-controlled pendulum about the upright position with the TRUE sin:
#   theta'' = (g/l) sin(theta) - b theta' + u / (m l^2),
# g/l = 9.81 1/s^2 (l = 1 m, m = 1 kg), damping b = 0.1 1/s, on large angles
# |theta| <= 2.5 rad (143 degrees). sin is replaced by its Chebyshev fit of
# degree 8 on the box; the remainder |g sin - p| <= 4.04e-4 and that of its
# derivative, 1.22e-2, are enclosed rigorously (Taylor models, Arb balls) and
# the contraction condition carries the matching margin (extension
# remainder, docs/nonpolynomial.md), so the certificate holds for the true
# pendulum. Compare pendulum.yaml: the cubic Taylor model on |theta| <= 1.
name: pendulum_true
states: [theta, omega]
inputs: [u]
parameters: {g: 9.81, b: 0.1}
fit_degree: 8
dynamics:
  theta: omega
  omega: g*sin(theta) - b*omega
input_matrix: [[0], [1]]
domain:
  box: {theta: [-2.5, 2.5], omega: [-3, 3]}
metric:
  degree: 2
  rho_degree: 2
  lambda: 0.5
solver: {name: clarabel, max_iter: 500}
simulation:
  x0: [[2.0, 0.0], [-1.5, 1.0]]
  horizon: 5.0
