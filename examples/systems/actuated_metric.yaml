# A slow state whose damping and forcing are scheduled by an actuator state:
#   x1' = x1 (x2^2 - 1) + x2^2 / 2,   x2' = u,
# on |x1| <= 0.4, |x2| <= 2. The input drives x2 (B = e2, Bperp = e1), so the
# B-perp condition is the scalar
#   c = -x1' dW11/dx1 + 2 (x2^2 - 1) W11 + 2 x2 (2 x1 + 1) W12 + 2 lambda W11 < 0,
# and the form needs only Bperp' (dW/dx2) Bperp = dW11/dx2 = 0: W12 and W22
# may depend on the actuated state x2. They must, for this rate:
# * With W independent of x2 (dW/dx B = 0 on all of W, what listing x2 in
#   depends_on imposed before), c(0.4, 2) + c(0.4, -2) < 0 gives
#   3.2 W11' > 2 (3 + lambda) W11 and c(0.4, 0) < 0 gives 0.4 W11' < 2 (1 -
#   lambda) W11, hence lambda < 5/9 for every such W, of any degree.
# * W = [[1, -5 x2], [-5 x2, 1 + 50 x2^2]] gives c <= -2 (1 - lambda) for
#   every lambda < 1, and lambda < 1 is necessary (c(0, 0) = 2 (lambda - 1) W11).
# So lambda = 0.8 is proved only with W depending on x2 (docs/system-file.md,
# "W and the actuated states"). The controller is the min-norm one.
name: actuated_metric
description: a metric that must depend on the actuated state (form bperp)
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x1*(x2**2 - 1) + x2**2/2
  x2: 0
input_matrix: [[0], [1]]
domain:
  box: {x1: [-0.4, 0.4], x2: [-2, 2]}
metric:
  degree: 2
  depends_on: [x1, x2]
  form: bperp
  lambda: 0.8
  objective: condition
solver: {name: clarabel, max_iter: 500}
simulation:
  x0: [[0.3, 1.0], [-0.3, -1.0]]
  horizon: 6.0
