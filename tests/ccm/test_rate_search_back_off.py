"""A rate search with an optimising objective judges every rate on its own.

The condition objective backs off from each step's optimum (a bound on
alpha2 and a Gram-margin objective). That back-off must not carry over to
the next rate of the bisection: for ``x' = A x`` with eigenvalues -1 and -2
a metric exists for every rate below 1, but a non-normal ``A`` needs a
larger alpha2 as the rate grows, so a bound kept from an earlier step made
the search stop near 0.76.
"""

import numpy as np
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, maximize_lambda, synthesize


def test_condition_search_finds_the_largest_rate_of_a_non_normal_system():
    A = np.array([[-1.0, 3.0], [0.0, -2.0]])
    system = System.from_statespace(A, np.zeros((2, 0)), name="nonnormal")
    # A fixed rate of 0.9 is proved directly, so the search must get past it.
    assert synthesize(system, degree=0, lam=0.9).verified
    best = maximize_lambda(system, degree=0, upper=2.0, tol=1e-2)
    assert best.verified and best.options.objective == "condition"
    assert 0.99 - 1e-2 <= best.lam < 1.0
    first = best.search["first_infeasible"]
    assert first is not None and first >= 1.0 - 1e-2


def test_the_first_infeasible_rate_is_infeasible_when_solved_on_its_own():
    # Double integrator on a box with alpha2 / alpha1 <= 10: the bisection's
    # first infeasible rate must be infeasible for a direct solve too (a
    # stale back-off reported 1.29 here, which a direct solve proves).
    p, q = sp.symbols("p q")
    system = System(
        [p, q], ["u"], [q, 0], [[0], [1]], domain=Box([p, q], [-1, -1], [1, 1]), name="di"
    )
    best = maximize_lambda(system, degree=0, rho_degree=0, upper=20.0, tol=0.05, max_condition=10)
    first = best.search["first_infeasible"]
    assert best.verified and 1.35 < best.lam < first <= best.lam + 0.05
    direct = synthesize(system, degree=0, rho_degree=0, lam=first, max_condition=10)
    assert direct.status == "infeasible", direct.message
