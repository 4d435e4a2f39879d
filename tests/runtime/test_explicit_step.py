"""The lean explicit step of ``CCMController(mode="explicit")`` against the checked one.

``u = u_ref + k(x) - k(x_ref)`` on the seed's 3-state system with its proved
linear law (``examples/systems/ccm3_explicit.yaml``, synthesised here, about
2-5 s). Float arrays of the right shapes take the lean step; anything else
(lists, here) takes the checked step. Both must give the same ``u``, bit for
bit, and the same flags, refuse non-finite input, and flag states outside
the certified box ``[-2, 2]^3``; a non-finite law gives ``u = u_ref`` with
no guarantee, as the other modes do.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from sosccm.ccm import synthesize
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.runtime import CCMController, OutsideDomainWarning
from sosccm.systemfile import load_system_file

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def module(tmp_path_factory):
    spec = load_system_file(ROOT / "examples/systems/ccm3_explicit.yaml")
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified and "explicit" in result.certificate.extensions, result.warnings
    folder = tmp_path_factory.mktemp("explicit_step")
    return load_metric_module(
        write_metric_module(result.certificate, folder, report=result.verification)
    )


class _Proxy:
    """The module with some attributes replaced (a hand-written module's stand-in)."""

    def __init__(self, base, **replace):
        self._base, self._replace = base, replace

    def __getattr__(self, name):
        if name in self._replace:
            value = self._replace[name]
            if value is None:
                raise AttributeError(name)
            return value
        return getattr(self._base, name)


def _flags(ctrl):
    d = ctrl.last_diagnostics
    return d.path, d.in_domain, d.guaranteed, d.fallback, d.feedback


def _pairs():
    """Pairs of states in and out of the box, and reference inputs."""
    rng = np.random.default_rng(16)
    X = rng.uniform(-2.6, 2.6, size=(400, 3))
    R = rng.uniform(-2.6, 2.6, size=(400, 3))
    X[:8] = [2.0, -2.0, 2.0]  # on the boundary: inside
    R[:4] = np.nextafter(2.0, 3.0)  # just outside
    return X, R, rng.normal(size=(400, 1))


def test_lean_step_equals_checked_step_bit_for_bit(module):
    lean, checked = CCMController(module, "explicit"), CCMController(module, "explicit")
    X, R, U = _pairs()
    inside = np.all(np.abs(X) <= 2, axis=1) & np.all(np.abs(R) <= 2, axis=1)
    assert 50 < inside.sum() < 350  # both kinds of step occur
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideDomainWarning)
        for x, r, ur, ok in zip(X, R, U, inside, strict=True):
            u = lean.control(x, r, ur)
            u_checked = checked.control(x.tolist(), r.tolist(), ur.tolist())
            assert u.dtype == np.float64 and u.shape == (1,)
            assert np.array_equal(u, u_checked)
            assert _flags(lean) == _flags(checked) == ("explicit", ok, ok, False, True)
            # The law itself, against the module's batched k (other float ops).
            expected = ur + module.k(x) - module.k(r)
            assert np.allclose(u, expected, rtol=1e-13, atol=1e-13)
            assert np.array_equal(lean.last_diagnostics.correction, u - ur)
            assert lean.last_diagnostics.solve_time > 0


def test_non_finite_arguments_are_refused(module):
    ctrl = CCMController(module, "explicit")
    good = (np.array([0.1, 0.2, 0.3]), np.zeros(3), np.array([0.5]))
    for index, name in enumerate(("x", "x_ref", "u_ref")):
        for bad_value in (np.nan, np.inf, -np.inf):
            args = [a.copy() for a in good]
            args[index][0] = bad_value
            with pytest.raises(ValueError, match=f"{name} must be finite"):
                ctrl.control(*args)
            with pytest.raises(ValueError, match=f"{name} must be finite"):
                ctrl.control(*[a.tolist() for a in args])
    with pytest.raises(ValueError, match="shape"):
        ctrl.control(np.zeros(4), np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match="real"):
        ctrl.control(np.zeros(3, dtype=complex), np.zeros(3), np.zeros(1))
    # A refused step leaves the previous diagnostics in place.
    u = ctrl.control(*good)
    assert _flags(ctrl) == ("explicit", True, True, False, True)
    assert np.array_equal(u, good[2] + module.k_difference(good[0], good[1]))


def test_leaving_the_domain_is_flagged_and_warned_once(module):
    ctrl = CCMController(module, "explicit")
    outside = np.array([2.5, 0.0, 0.0])
    with pytest.warns(OutsideDomainWarning, match="certified domain"):
        ctrl.control(outside, np.zeros(3), np.zeros(1))
    assert _flags(ctrl) == ("explicit", False, False, False, True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OutsideDomainWarning)  # only the first time
        ctrl.control(np.zeros(3), outside, np.zeros(1))
        assert not ctrl.last_diagnostics.guaranteed
        u = ctrl.control(np.zeros(3), np.full(3, 1.5), np.zeros(1))
        assert ctrl.last_diagnostics.guaranteed
    assert np.allclose(u, -module.k(np.full(3, 1.5)), rtol=1e-14)


def test_non_finite_law_gives_no_feedback(module):
    def overflow(x, x_ref, u_ref):
        return (float("inf"),)

    ctrl = CCMController(_Proxy(module, explicit_input=overflow), "explicit")
    ur = np.array([0.25])
    u = ctrl.control(np.zeros(3), np.zeros(3), ur)
    assert np.array_equal(u, ur) and u is not ur
    d = ctrl.last_diagnostics
    assert (d.path, d.feedback, d.guaranteed, d.fallback) == ("none", False, False, True)
    assert "non-finite explicit law" in d.fallback_reason


def test_other_domains_and_modules_without_the_fast_law(module):
    X, R, U = _pairs()
    # No DOMAIN (a hand-written module): the step asks in_domain; no
    # explicit_input (an older module): the law comes from k.
    plain = CCMController(_Proxy(module, DOMAIN=None, explicit_input=None), "explicit")
    lean = CCMController(module, "explicit")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutsideDomainWarning)
        for x, r, ur in zip(X[:60], R[:60], U[:60], strict=True):
            u = plain.control(x, r, ur)
            assert np.allclose(u, lean.control(x, r, ur), rtol=1e-13, atol=1e-13)
            ok = bool(module.in_domain(x) and module.in_domain(r))
            assert _flags(plain) == _flags(lean) == ("explicit", ok, ok, False, True)


def test_a_law_of_the_wrong_size_or_type_is_refused_at_construction(module):
    def two(x, x_ref, u_ref):
        return (0.0, 0.0)

    def complex_value(x, x_ref, u_ref):
        return (1j,)

    for law in (two, complex_value):
        with pytest.raises(ValueError, match="must give 1 floats"):
            CCMController(_Proxy(module, explicit_input=law), "explicit")
