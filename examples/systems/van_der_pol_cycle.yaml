# Van der Pol oscillator, mu = 1: x' = y, y' = (1 - x^2) y - x. Its limit cycle
# (period 6.663, |x| <= 2.009, |y| <= 2.678) lies in the annulus 1 <= r^2 <= 9.
# Form transverse (docs/transverse.md) certifies transverse contraction
#   -d_f W + A W + W A' - rho f f' + 2 lambda W <= -eps I
# on that annulus. Circles are not level sets the flow crosses inwards
# (d(r^2)/dt = 2 (1 - x^2) y^2 changes sign on them), so this file claims the
# transverse condition only: the forward invariance of a region needs other
# polynomials (extension invariant), see docs/transverse.md.
name: van_der_pol_cycle
description: transverse contraction around the van der Pol limit cycle (mu = 1)
states: [x, y]
dynamics:
  x: y
  y: (1 - x**2)*y - x
domain:
  semialgebraic:
    inequalities: [x**2 + y**2 - 1, 9 - x**2 - y**2]
    center: [0, 0]
    halfwidth: [3, 3]
    witness: [2, 0]
metric:
  form: transverse
  degree: 2
  rho_degree: 2
  lambda: 0.05
  multiplier_degree: 4
solver: {name: clarabel}
