"""The remainder's rate shift: Young's inequality instead of ``2 ||E|| ||W||``.

``E W + W E' <= 2 s W + alpha2 E E' / (2 s)``: the polynomial condition is
proved at rate ``lambda + s`` with the margin ``eps + sum_k d_k g_k +
D_norm^2 alpha2 / (2 s)``. On the true pendulum (fit degree 8, |theta| <=
2.5, lambda 0.5) this shrinks the remainder margin from 0.183 (no shift) to
0.028 at s = 0.02, and the certificate still holds for the true model at
lambda 0.5. Tampering with the shift is exit 1.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import pytest
import sympy

from sosccm.ccm import System, synthesize
from sosccm.certificate.codec import from_document
from sosccm.certificate.domains import Box
from sosccm.certificate.extensions.remainder import rate_shift, remainder_margin
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.errors import OptionError
from sosccm.verify import check
from sosccm.verify.extensions.remainder import true_condition_samples

TH, W = sympy.symbols("theta omega")
TRUE_F = [W, sympy.Rational(981, 100) * sympy.sin(TH) - sympy.Rational(1, 10) * W]
BOX = Box([TH, W], [Fraction(-5, 2), -3], [Fraction(5, 2), 3])
OPTIONS = {"degree": 2, "rho_degree": 2, "lam": 0.5}


@pytest.fixture(scope="module")
def system():
    return System([TH, W], ["u"], TRUE_F, [[0], [1]], domain=BOX, fit_degree=8)


@pytest.fixture(scope="module")
def shifted(system):
    result = synthesize(system, extensions={"remainder": {"rate_shift": 0.02}}, **OPTIONS)
    assert result.verified, result.message
    return result


def test_shift_shrinks_the_margin_and_still_proves_the_true_model(system, shifted):
    plain = synthesize(system, **OPTIONS)
    assert plain.verified, plain.message
    cert = shifted.certificate
    fields = cert.extensions["remainder"]
    assert rate_shift(fields) == Fraction(1, 50)
    assert cert.lam == 0.5  # the rate proved for the true model, not lambda + s
    # The margin is eps + sum d_k g_k + D_norm^2 alpha2 / (2 s), exactly.
    main_c = next(c for c in cert.constraints if c.condition == "contraction")
    extra = sum((dk * gk for dk, gk in zip(fields["d"], fields["dW_bounds"], strict=True) if gk), 0)
    s = Fraction(1, 50)
    assert main_c.margin == cert.eps + extra + fields["D_norm"] ** 2 * cert.alpha2 / (2 * s)
    shifted_margin = float(remainder_margin(fields, cert.alpha2))
    plain_cert = plain.certificate
    plain_margin = float(remainder_margin(plain_cert.extensions["remainder"], plain_cert.alpha2))
    # Measured: 0.183 without the shift, 0.0279 with s = 0.02 (conditions 7.51 and 7.50).
    assert 0.17 < plain_margin < 0.19
    assert 0.02 < shifted_margin < 0.03
    assert float(cert.alpha2 / cert.alpha1) < 8.0
    # The true contraction condition at lambda 0.5 (not 0.52), sampled.
    (worst, _), _ = true_condition_samples(cert, 500)
    assert worst > 0
    # The field survives the JSON round trip.
    doc = cert.to_dict()
    assert doc["extensions"]["remainder"]["rate_shift"] == "0.02"
    assert rate_shift(from_document(doc).extensions["remainder"]) == s


def _tampered(cert, change) -> dict:
    doc = copy.deepcopy(cert.to_dict())
    change(doc["extensions"]["remainder"])
    doc["sha256"] = hash_document(doc)
    return doc


@pytest.mark.parametrize(
    "change",
    [
        lambda e: e.update(rate_shift="1/10"),  # a smaller claimed margin
        lambda e: e.pop("rate_shift"),  # the 2 D_norm alpha2 margin, with the shifted identity
        lambda e: e.update(rate_shift="1/1000"),  # a larger margin than the Gram data carries
    ],
    ids=["larger_shift", "no_shift", "smaller_shift"],
)
def test_tampered_shift_is_exit_1(shifted, change, tmp_path):
    doc = _tampered(shifted.certificate, change)
    report = check(doc, samples=200)
    assert not report.proved
    assert any(c.name == "margins" and not c.ok for c in report.checks), report.message
    path = tmp_path / "tampered.cert.json"
    path.write_text(json.dumps(doc))
    assert main(["verify", str(path)]) == 1


@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf"), 1e9, "0.01", True])
def test_bad_rate_shift_is_refused(system, value):
    with pytest.raises(OptionError, match="rate_shift"):
        synthesize(system, extensions={"remainder": {"rate_shift": value}}, **OPTIONS)


def test_zero_or_negative_shift_in_a_certificate_is_refused(shifted):
    for value in ("0", "-1/100"):
        doc = _tampered(shifted.certificate, lambda e, v=value: e.update(rate_shift=v))
        with pytest.raises(Exception, match="rate_shift"):
            from_document(doc)


def test_a_large_shift_is_proved_with_the_remainder_fields_in_the_first_proof(system):
    # The shift moves 2 s W into the rate. A first proof of the form's
    # conditions WITHOUT the remainder's fields checks another claim (rate
    # lambda, margin eps) whose identity differs from the solved one by
    # 2 s y'T'WTy: at s = 0.3 that residual broke s_0 (bound -0.8) and the
    # metric was reported unverified. The remainder shapes the form's
    # condition, so its fields are in the first proof.
    from sosccm.ccm.certificate import first_proof_extensions
    from sosccm.ccm.options import CCMOptions
    from sosccm.ccm.program import CCMProgram

    result = synthesize(system, extensions={"remainder": {"rate_shift": 0.3}}, **OPTIONS)
    assert result.verified, result.message
    assert rate_shift(result.certificate.extensions["remainder"]) == Fraction(3, 10)
    assert 9.0 < result.certificate.alpha2 < 11.5  # measured 10.16
    program = CCMProgram(system, CCMOptions(**OPTIONS))
    assert [e.name for e in first_proof_extensions(program)] == ["remainder"]
