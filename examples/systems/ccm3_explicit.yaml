# The seed's 3-state system (examples/systems/ccm3.yaml) with a proved explicit
# feedback law (docs/explicit_feedback.md): stage 1 finds the metric W(x) on
# the box, stage 2 fixes it and finds k(x) with K = dk/dx such that the closed
# loop x' = f + B k contracts at lambda_k in that metric. The runtime law is
# u = u_ref + k(x) - k(x_ref): no geodesic, no online optimisation.
# Stage 1 here is a feasibility search: the condition-number optimum of
# ccm3.yaml sits on the boundary of the feasible set, where no polynomial
# k(x) of degree <= 3 was found (stage 2 infeasible, reported as such).
name: ccm3_explicit
description: Manchester-Slotine 3-state benchmark with a two-stage explicit feedback law
states: [x1, x2, x3]
inputs: [u]
dynamics:
  x1: -x1 + x3
  x2: x1**2 - x2 - 2*x1*x3 + x3
  x3: -x2
input_matrix: [[0], [0], [1]]
domain:
  box: {x1: [-2, 2], x2: [-2, 2], x3: [-2, 2]}
metric:
  degree: 4
  depends_on: [x1, x2]
  form: rho
  rho_degree: 2
  lambda: 0.5
  eps: 1.0e-3
  objective: feasibility
  multiplier_degree: 2
  extensions:
    explicit: {degree: 1, lambda: 0.5}
solver: {name: clarabel, max_iter: 500}
simulation:
  x0: [[0.5, -0.5, 0.5], [-0.5, 0.5, -0.5]]
  horizon: 10.0
