"""An edited metric module is never reported as verified.

The class of attack: a generated ``*_metric.py`` says ``VERIFIED = True``
for a proved certificate, and the runtime then skips checks the proof makes
unnecessary (W positive definite). Edited by hand (W negated, LAMBDA raised,
rho or a domain bound changed, the code changed), it used to keep the label.
Now the module checks the SHA-256 of its own source on import: any edit
gives ``INTEGRITY_OK = False``, ``VERIFIED = False`` and a warning, so the
runtime and ``sosccm simulate`` treat it as unverified. ``sosccm verify CERT
--module FILE`` proves (without importing it) that a file is the module
generated from the certificate; it exits 1 for every edit, including one
whose self-check digest was recomputed.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sosccm.certificate import load_certificate
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.codegen import compare_metric_module, load_metric_module, write_metric_module
from sosccm.runtime import CCMController
from sosccm.verify import check

EDITED = "not the file sosccm generated"


def _sub(pattern: str, replacement: str, count: int = 1) -> Callable[[str], str]:
    def edit(text: str) -> str:
        out, done = re.subn(pattern, replacement, text, count=count, flags=re.MULTILINE)
        assert done, f"the edit {pattern!r} found nothing to change"
        return out

    return edit


def _negate_block(name: str) -> Callable[[str], str]:
    # Every number of the packed list `name` (between "name = [" and "]") negated.
    def edit(text: str) -> str:
        start = text.index(f"\n{name} = [\n") + len(name) + 6
        end = text.index("\n]", start)
        block = re.sub(r"(?<![\w.])(-?)(\d[\d.e+-]*)", _flip, text[start:end])
        assert block != text[start:end]
        return text[:start] + block + text[end:]

    return edit


def _flip(match: re.Match) -> str:
    return match.group(2) if match.group(1) else "-" + match.group(2)


def _both(*edits: Callable[[str], str]) -> Callable[[str], str]:
    def edit(text: str) -> str:
        for one in edits:
            text = one(text)
        return text

    return edit


# (certificate kind, what is edited, the edit, a check that the edit took effect)
EDITS = {
    "negate W (data)": ("rho_box", _negate_block("_METRIC_VALUES"), None),
    # W is also a column block of the fused (W, rho, B) table the controller reads.
    "negate W everywhere": (
        "rho_box",
        _both(_negate_block("_METRIC_VALUES"), _negate_block("_WRHOB_VALUES")),
        lambda m, ref: np.allclose(m.W_rho_B(np.zeros(2))[0], -ref.W(np.zeros(2))),
    ),
    "negate W (code)": (
        "rho_box",
        _sub(r"^_W_COEF = np\.", "_W_COEF = -np."),
        lambda m, ref: np.allclose(m.W(np.zeros(2)), -ref.W(np.zeros(2))),
    ),
    "negate W (function)": (
        "rho_box",
        _sub(r"(def W\(x\):\n(?:.*\n){4})        return r", r"\1        return -r"),
        lambda m, ref: np.allclose(m.W(np.zeros(2)), -ref.W(np.zeros(2))),
    ),
    "raise LAMBDA": (
        "rho_box",
        _sub(r"^LAMBDA = [-+.e0-9]+$", "LAMBDA = 50.0"),
        lambda m, ref: m.LAMBDA == 50.0,
    ),
    "scale rho": (
        "rho_box",
        _sub(r"(_RHO_VALUES = \[\n    )", r"\g<1>1000.0 * "),
        lambda m, ref: not np.allclose(m.rho(np.zeros(2)), ref.rho(np.zeros(2))),
    ),
    "widen the domain": (
        "rho_box",
        _sub(r'^(DOMAIN = .*"upper": \[)', r"\g<1>99.0 + "),
        lambda m, ref: m.in_domain(np.array([50.0, 0.0])),
    ),
    "move a domain generator": (
        "semialgebraic",
        _sub(r"(_DOMAIN_VALUES = \[\n    )", r"\g<1>100.0 + "),
        lambda m, ref: m.in_domain(np.array([3.0, 0.0])),
    ),
    "lower the input gain": (
        "guaranteed_cost",
        _sub(r"^INPUT_GAIN = \[\[", "INPUT_GAIN = [[0.001 * "),
        lambda m, ref: m.INPUT_GAIN[0][0] == 0.001 * ref.INPUT_GAIN[0][0],
    ),
    "a comment added": ("rho_box", lambda text: text + "# reviewed\n", None),
    "one space": ("analysis_ball", _sub(r"^EPS = ", "EPS =  "), None),
}


@pytest.fixture(scope="module")
def proved(certificate_documents, tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """Per kind: (certificate file, module generated with its proof)."""
    folder = tmp_path_factory.mktemp("integrity")
    out = {}
    for kind, doc in certificate_documents.items():
        report = check(doc)
        assert report.proved, kind
        cert_path = folder / f"{kind}.cert.json"
        cert_path.write_text(json.dumps(doc))
        module = write_metric_module(load_certificate(doc), folder / f"{kind}_metric.py", report)
        out[kind] = (cert_path, module)
    return out


def _load(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an intact module warns about nothing
        return load_metric_module(path)


def _edited(path: Path, edit: Callable[[str], str], tmp_path: Path) -> Path:
    (tmp_path / "edited").mkdir(exist_ok=True)
    target = tmp_path / "edited" / path.name
    target.write_bytes(edit(path.read_text()).encode())
    return target


def test_intact_modules_are_verified(proved, capsys):
    for kind, (cert_path, module) in proved.items():
        m = _load(module)
        assert m.INTEGRITY_OK is True and m.VERIFIED is True, kind
        if m.NINPUTS:
            assert CCMController(m, "min_norm")._pd_certified, kind
        assert main(["verify", str(cert_path), "--module", str(module), "-q"]) == 0, kind
    cert_path, module = proved["rho_box"]
    assert main(["verify", str(cert_path), "--module", str(module)]) == 0
    assert "MATCHES the proved certificate (VERIFIED = True)" in capsys.readouterr().out


@pytest.mark.parametrize("label", list(EDITS))
def test_edited_module_is_not_verified(proved, tmp_path, capsys, label):
    kind, edit, took_effect = EDITS[label]
    cert_path, module = proved[kind]
    path = _edited(module, edit, tmp_path)
    with pytest.warns(UserWarning, match=EDITED):
        m = load_metric_module(path)
    assert m.INTEGRITY_OK is False and m.VERIFIED is False
    if took_effect is not None:
        assert took_effect(m, _load(module)), "the edit did not change the module"
    if m.NINPUTS:  # the controller does not trust W to be positive definite
        assert not CCMController(m, "min_norm")._pd_certified
    status = main(["verify", str(cert_path), "--module", str(path), "--json", "-q"])
    summary = json.loads(capsys.readouterr().out)
    assert status == 1 and summary["module"]["matches"] is False
    assert summary["module"]["difference"].startswith("line ")


def test_first_difference_names_the_item(proved, tmp_path):
    cert_path, module = proved["rho_box"]
    cert = load_certificate(cert_path)
    report = check(cert_path)
    for label, item in (
        ("raise LAMBDA", "(in LAMBDA)"),
        ("scale rho", "(in _RHO_VALUES)"),
        ("negate W (function)", "(in W)"),
        ("negate W (code)", "(in _W_COEF)"),
    ):
        path = _edited(module, EDITS[label][1], tmp_path)
        match = compare_metric_module(cert, report, path)
        assert not match.matches and item in match.difference, (label, match.difference)


def test_negated_metric_is_checked_by_the_controller(proved, tmp_path):
    # Verified, the controller would trust W to be positive definite on the
    # domain and solve with it; the edited module is checked and refused.
    _, module = proved["rho_box"]
    with pytest.warns(UserWarning, match=EDITED):
        m = load_metric_module(_edited(module, EDITS["negate W everywhere"][1], tmp_path))
    x, x_ref, u_ref = np.array([0.3, -0.2]), np.array([0.0, 0.0]), np.array([0.0])
    controller = CCMController(m, "line")
    np.testing.assert_array_equal(controller.control(x, x_ref, u_ref), u_ref)
    d = controller.last_diagnostics
    assert d.fallback and "positive definite" in d.fallback_reason
    intact = CCMController(_load(module), "line")
    intact.control(x, x_ref, u_ref)
    assert not intact.last_diagnostics.fallback


@pytest.mark.parametrize("label", ["raise LAMBDA", "negate W (code)"])
def test_simulate_reports_an_edited_module_unverified(proved, tmp_path, capsys, label):
    kind, edit, _ = EDITS[label]
    path = _edited(proved[kind][1], edit, tmp_path)
    args = ["simulate", str(path), "--json", "-q", "--horizon", "0.2"]
    with pytest.warns(UserWarning, match=EDITED):
        main([*args, "-o", str(tmp_path / "sim.png")])
    assert json.loads(capsys.readouterr().out)["verified"] is False
    main([*args[:1], str(proved[kind][1]), *args[2:], "-o", str(tmp_path / "intact.png")])
    assert json.loads(capsys.readouterr().out)["verified"] is True


def test_relabelling_an_unverified_module_does_not_verify_it(proved, tmp_path):
    cert_path, _ = proved["rho_box"]
    module = write_metric_module(load_certificate(cert_path), tmp_path / "plain_metric.py")
    assert _load(module).VERIFIED is False
    path = _edited(module, _sub(r"^VERIFIED = False$", "VERIFIED = True"), tmp_path)
    with pytest.warns(UserWarning, match=EDITED):
        m = load_metric_module(path)
    assert m.VERIFIED is False and m.INTEGRITY_OK is False
    assert main(["verify", str(cert_path), "--module", str(path), "-q"]) == 1


def _reseal(text: str) -> str:
    # What a deliberate forger does: recompute the self-check digest.
    zeros = re.sub(r'^_SOURCE_SHA256 = ".*"$', '_SOURCE_SHA256 = "' + "0" * 64 + '"', text,
                   flags=re.MULTILINE)  # fmt: skip
    digest = hashlib.sha256(zeros.encode()).hexdigest()
    return zeros.replace("0" * 64 + '"', digest + '"')


def test_a_forged_digest_passes_the_self_check_but_not_the_proof(proved, tmp_path, capsys):
    cert_path, module = proved["rho_box"]
    path = _edited(module, lambda t: _reseal(EDITS["raise LAMBDA"][1](t)), tmp_path)
    m = _load(path)
    assert m.INTEGRITY_OK is True and m.LAMBDA == 50.0  # the self-check detects edits only
    assert main(["verify", str(cert_path), "--module", str(path), "-q"]) == 1
    assert _reseal(module.read_text()) == module.read_text()  # the digest scheme as documented


def test_line_ends_do_not_matter(proved, tmp_path):
    cert_path, module = proved["rho_box"]
    path = tmp_path / module.name
    path.write_bytes(module.read_bytes().replace(b"\n", b"\r\n"))
    m = _load(path)
    assert m.INTEGRITY_OK is True and m.VERIFIED is True
    assert main(["verify", str(cert_path), "--module", str(path), "-q"]) == 0


def test_a_module_without_readable_source_is_not_verified(proved):
    _, module = proved["rho_box"]
    namespace: dict = {"__name__": "from_text"}
    with pytest.warns(UserWarning, match=EDITED):
        exec(compile(module.read_text(), "<text>", "exec"), namespace)  # noqa: S102 - our module
    assert namespace["VERIFIED"] is False and namespace["INTEGRITY_OK"] is False


def test_unverified_module_of_a_proved_certificate(certificate_documents, tmp_path, capsys):
    doc = certificate_documents["rho_box"]
    cert_path = tmp_path / "c.cert.json"
    cert_path.write_text(json.dumps(doc))
    module = write_metric_module(load_certificate(doc), tmp_path / "m.py")
    assert main(["verify", str(cert_path), "--module", str(module)]) == 0
    assert "generated without the proof (VERIFIED = False)" in capsys.readouterr().out


def test_module_of_an_unproved_certificate(certificate_documents, tmp_path, capsys):
    doc = copy.deepcopy(certificate_documents["rho_box"])
    doc["metric"]["lambda"] = "1000"  # a false claim, hash recomputed
    doc["sha256"] = hash_document(doc)
    cert_path = tmp_path / "c.cert.json"
    cert_path.write_text(json.dumps(doc))
    module = write_metric_module(load_certificate(doc), tmp_path / "m.py")
    assert main(["verify", str(cert_path), "--module", str(module), "--json", "-q"]) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary["verified"] is False and summary["module"]["matches"] is True
    assert summary["module"]["labelled_verified"] is False


def test_module_of_another_certificate(proved, capsys):
    cert_path, _ = proved["rho_box"]
    _, other = proved["rho_global"]
    assert main(["verify", str(cert_path), "--module", str(other), "--json", "-q"]) == 1
    assert json.loads(capsys.readouterr().out)["module"]["difference"].startswith("line 1 ")


def test_unusable_module_arguments(proved, tmp_path, capsys):
    cert_path, module = proved["rho_box"]
    for target in (tmp_path / "missing.py", tmp_path):
        assert main(["verify", str(cert_path), "--module", str(target), "-q"]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    bad = tmp_path / "bad.cert.json"
    bad.write_text("{}")
    assert main(["verify", str(bad), "--module", str(module), "-q"]) == 2
