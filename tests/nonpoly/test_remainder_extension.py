"""Extension ``remainder``: certificates that hold for the TRUE trigonometric model.

The pendulum ``theta'' = g sin(theta) - b theta' + u`` on ``|theta| <= 2.5``
is synthesised with the fit of degree 8; the certificate is proved, the
re-derived remainders confirm the claimed ``d`` and ``D``, and tampering
with a bound, a fit coefficient, a true expression or ``D_norm`` gives
``sosccm verify`` exit 1. A metric proved for a coarse fit *without* the
margin is violated by the true model, so the margin is not decoration.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import numpy as np
import pytest
import sympy

from sosccm.ccm import System, synthesize
from sosccm.certificate import save_certificate
from sosccm.certificate.codec import from_document
from sosccm.certificate.domains import Box
from sosccm.certificate.model import Certificate, hash_document
from sosccm.cli import main
from sosccm.verify import check
from sosccm.verify.extensions.remainder import true_condition_samples

TH, W = sympy.symbols("theta omega")
G, B = sympy.Rational(981, 100), sympy.Rational(1, 10)
TRUE_F = [W, G * sympy.sin(TH) - B * W]
BOX = Box([TH, W], [Fraction(-5, 2), -3], [Fraction(5, 2), 3])
OPTIONS = {"degree": 2, "rho_degree": 2, "lam": 0.5}


@pytest.fixture(scope="module")
def proved():
    system = System([TH, W], ["u"], TRUE_F, [[0], [1]], domain=BOX, fit_degree=8)
    result = synthesize(system, **OPTIONS)
    assert result.verified, result.message
    return system, result


def test_true_pendulum_is_proved(proved):
    system, result = proved
    cert, report = result.certificate, result.verification
    fields = cert.extensions["remainder"]
    # g sin on |theta| <= 2.5 at degree 8: d = 4.04e-4, D = 1.22e-2 (stored, 1/8 slack).
    assert fields["d"] == (0, Fraction(101, 250000))
    assert fields["D"] == ((0, 0), (Fraction(61, 5000), 0))
    assert fields["D_norm"] == Fraction(61, 5000)
    assert fields["fit_degree"] == 8
    # The fit is the certificate's f, exactly.
    assert cert.f == system.model.exact_fits()
    checks = {c.name: c for c in report.checks}
    for name in ("bounds", "D_norm", "dW_bounds", "true_model_sampling"):
        assert checks[f"remainder.{name}"].ok, checks[f"remainder.{name}"].message
    # The form's margin is eps + sum d_k g_k + 2 D_norm alpha2, exactly.
    main_c = next(c for c in cert.constraints if c.condition == "contraction")
    g = fields["dW_bounds"]
    extra = sum((dk * gk for dk, gk in zip(fields["d"], g, strict=True) if gk is not None), 0)
    assert main_c.margin == cert.eps + extra + 2 * fields["D_norm"] * cert.alpha2
    assert main_c.margin > cert.eps
    (worst, _), _ = true_condition_samples(cert, 500)
    assert worst > 0


def _tampered(cert: Certificate, change) -> dict:
    doc = copy.deepcopy(cert.to_dict())
    change(doc)
    doc["sha256"] = hash_document(doc)  # a consistent hash: only the content is wrong
    return doc


def _set_d(doc):
    doc["extensions"]["remainder"]["d"][1] = "1e-7"


def _set_D(doc):
    doc["extensions"]["remainder"]["D"][1][0] = "1e-5"


def _set_D_norm(doc):
    doc["extensions"]["remainder"]["D_norm"] = "1e-6"


def _set_fit(doc):
    terms = doc["system"]["f"][1]
    coefficients = terms["coefficients"]
    k = max(range(len(coefficients)), key=lambda i: abs(float(Fraction(coefficients[i]))))
    coefficients[k] = str(Fraction(coefficients[k]) * Fraction(101, 100))


def _set_true_f(doc):
    tree = json.dumps(doc["extensions"]["remainder"]["true_f"][1])
    assert '"9.81"' in tree
    doc["extensions"]["remainder"]["true_f"][1] = json.loads(tree.replace('"9.81"', '"9.8"'))


@pytest.mark.parametrize(
    ("change", "failing"),
    [
        (_set_d, "remainder.bounds"),
        (_set_D, "remainder.bounds"),
        (_set_D_norm, "remainder.D_norm"),
        (_set_fit, "remainder.bounds"),
        (_set_true_f, "remainder.bounds"),
    ],
    ids=["d", "D", "D_norm", "fit_coefficient", "true_expression"],
)
def test_tampering_is_exit_1(proved, change, failing, tmp_path, capsys):
    _, result = proved
    doc = _tampered(result.certificate, change)
    report = check(doc, samples=200)
    assert not report.proved
    assert any(c.name == failing and not c.ok for c in report.checks), report.message
    path = tmp_path / "tampered.cert.json"
    path.write_text(json.dumps(doc))
    assert main(["verify", str(path)]) == 1
    assert "NOT PROVED" in capsys.readouterr().out


def test_coarse_fit_without_margin_is_rejected_for_the_true_model(tmp_path):
    # Degree-2 fit of sin on |theta| <= 2.5 (a line): a metric proved for the
    # polynomial p alone (no margin) ...
    exact = System([TH, W], ["u"], TRUE_F, [[0], [1]], domain=BOX, fit_degree=2)
    model = exact.model
    assert float(model.d[1]) > 0.5  # the line is far from g sin
    poly = System([TH, W], ["u"], list(model.fits), [[0], [1]], domain=BOX, name="fit_only")
    assert poly.model is None
    result = synthesize(poly, **OPTIONS)
    assert result.verified, result.message  # proved for the fit
    # ... with the true model attached, claiming margin eps only: rejected.
    doc = result.certificate.to_dict()
    doc["system"]["f"] = [p.to_json() for p in model.exact_fits()]
    doc["extensions"] = {
        "remainder": {
            "true_f": [t.to_json() for t in model.true_trees()],
            "fit_degree": 2,
            "d": [str(v) for v in model.d],
            "D": [[str(v) for v in row] for row in model.D],
            "D_norm": str(max(v for row in model.D for v in row) * 2),
            "dW_bounds": [None, None],
        }
    }
    doc["sha256"] = hash_document(doc)
    cert = from_document(doc)
    report = check(cert)
    assert not report.proved
    failed = {c.name for c in report.checks if not c.ok}
    # The claimed margin is not eps + the remainder margin, and the true
    # contraction condition is violated at sampled states.
    assert {"margins", "remainder.true_model_sampling"} <= failed, report.message
    (worst, _), point = true_condition_samples(cert, 2000)
    assert worst < -1e-3 and BOX.contains(np.array(point))
    path = tmp_path / "no_margin.cert.json"
    save_certificate(cert, path)
    assert main(["verify", str(path)]) == 1


def test_pendulum_true_example_through_synth(tmp_path, monkeypatch, capsys):
    from pathlib import Path

    from sosccm.certificate import load_certificate
    from sosccm.codegen import load_metric_module

    example = Path(__file__).parents[2] / "examples" / "systems" / "pendulum_true.yaml"
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    assert main(["synth", str(example), "-o", str(out), "--quiet"]) == 0
    cert = load_certificate(out / "pendulum_true.cert.json")
    fields = cert.extensions["remainder"]
    assert fields["d"] == (0, Fraction(101, 250000)) and fields["fit_degree"] == 8
    assert main(["verify", str(out / "pendulum_true.cert.json")]) == 0
    module = load_metric_module(out / "pendulum_true_metric.py")
    assert module.VERIFIED is True
    # The module's f and A are the true pendulum's, not the fit's.
    x = np.array([[2.4, 0.3], [-1.0, 2.0]])
    f_true = np.stack([x[:, 1], 9.81 * np.sin(x[:, 0]) - 0.1 * x[:, 1]], axis=1)
    assert np.allclose(module.f(x), f_true, rtol=0, atol=1e-14)
    assert np.allclose(module.A(x)[:, 1, 0], 9.81 * np.cos(x[:, 0]), rtol=0, atol=1e-14)
    assert "run failed" not in (out / "pendulum_true_report.md").read_text()
