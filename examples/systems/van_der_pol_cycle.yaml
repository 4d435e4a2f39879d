# Van der Pol oscillator, mu = 1: x' = y, y' = (1 - x^2) y - x; its limit cycle
# has period 6.663 and |x| <= 2.009, |y| <= 2.678.
# The certificate (docs/transverse.md) proves, on the region
#   R = {U(x) >= 6/5, V(x) <= 1},  U = 3/2 x^2 - x y + y^2,  V below (degree 6),
# (1) transverse contraction: -d_f W + A W + W A' - rho f f' + 2 lambda W <= -eps I
#     (form transverse), and
# (2) that R is compact, forward invariant and free of equilibria: dV/dt < 0 on
#     V = 1, dU/dt > 0 on U = 6/5, f'f > 0 on R, V - sigma x'x bounded below
#     (extension invariant),
# so every solution starting in R converges to the unique, orbitally stable
# limit cycle in R. U is the Lyapunov function of the reversed linearisation
# (A'P + PA = I); V came from a separate SOS search (-dV/dt + 2 (1 - V) - m -
# s (U - 6/5) SOS, V <= 0.8 on the cycle, V >= 1.05 on the circle of radius
# 4.5), rounded to 7 digits: this file's claim is proved from scratch by
# sosccm synth, whatever V's origin.
name: van_der_pol_cycle
description: certified limit cycle of the van der Pol oscillator (mu = 1)
states: [x, y]
dynamics:
  x: y
  y: (1 - x**2)*y - x
domain:
  semialgebraic:
    inequalities:
      - "3/2*x**2 - x*y + y**2 - 6/5"
      - "1 - (4.261757e-02*y**2 - 4.615417e-02*x*y + 2.738724e-02*x**2 - 1.563392e-05*y**3 + 2.289389e-04*x*y**2 + 7.844882e-06*x**2*y - 1.338829e-04*x**3 - 1.068090e-03*y**4 - 1.037644e-03*x*y**3 - 8.940454e-03*x**2*y**2 + 1.530488e-02*x**3*y - 2.408461e-06*x**4 - 4.529280e-06*y**5 + 2.893384e-05*x*y**4 - 1.030062e-04*x**2*y**3 + 8.616558e-05*x**3*y**2 - 1.738585e-05*x**4*y + 6.773447e-06*x**5 + 4.020476e-04*y**6 - 3.091913e-03*x*y**5 + 1.189337e-02*x**2*y**4 - 1.721297e-02*x**3*y**3 + 1.179076e-02*x**4*y**2 + 5.321461e-04*x**5*y + 6.382996e-05*x**6)"
    center: [0, 0]
    halfwidth: [5, 4.5]
    witness: [2, 0]
metric:
  form: transverse
  degree: 2
  rho_degree: 2
  lambda: 0.05
  multiplier_degree: 4
  extensions:
    invariant:
      V: "4.261757e-02*y**2 - 4.615417e-02*x*y + 2.738724e-02*x**2 - 1.563392e-05*y**3 + 2.289389e-04*x*y**2 + 7.844882e-06*x**2*y - 1.338829e-04*x**3 - 1.068090e-03*y**4 - 1.037644e-03*x*y**3 - 8.940454e-03*x**2*y**2 + 1.530488e-02*x**3*y - 2.408461e-06*x**4 - 4.529280e-06*y**5 + 2.893384e-05*x*y**4 - 1.030062e-04*x**2*y**3 + 8.616558e-05*x**3*y**2 - 1.738585e-05*x**4*y + 6.773447e-06*x**5 + 4.020476e-04*y**6 - 3.091913e-03*x*y**5 + 1.189337e-02*x**2*y**4 - 1.721297e-02*x**3*y**3 + 1.179076e-02*x**4*y**2 + 5.321461e-04*x**5*y + 6.382996e-05*x**6"
      V_inner: "3/2*x**2 - x*y + y**2"
      inner: "6/5"
      outer: 1
solver: {name: clarabel}
