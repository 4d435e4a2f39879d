# Torque-controlled pendulum about the upright position, polynomial model:
#   theta'' = (g/l) sin(theta) - b theta' + u / (m l^2),
# with g/l = 9.81 1/s^2 (l = 1 m, m = 1 kg), damping b = 0.1 1/s, and sin
# replaced by its cubic Taylor polynomial sin(t) ~ t - t^3/6. On |theta| <= 1
# rad the approximation error is below 1/120 (the next Taylor term), which is
# why the box limits theta to [-1, 1]. x1 = theta, x2 = theta'. This is the
# usual SOS treatment of the pendulum (Taylor-expanded trigonometric terms,
# e.g. in LQR-tree / region-of-attraction studies); the exact numbers are our
# choice.
name: pendulum
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: 9.81*(x1 - x1**3/6) - 0.1*x2
input_matrix: [[0], [1]]
domain:
  box: {x1: [-1, 1], x2: [-3, 3]}
metric:
  degree: 2
  rho_degree: 2
  lambda: 0.5
solver: {name: clarabel, max_iter: 500}
simulation:
  x0: [[0.8, 0.0], [-0.5, 1.0]]
  horizon: 5.0
  # The control is sampled and held: at dt = 0.0125 s (horizon / 400) the
  # min-norm law chatters and the energy of the first run ends 1.45 times
  # above its certified envelope; at 0.005 s it stays on it.
  dt: 0.005
units: {x1: rad, x2: rad/s, u: N m, t: s}
