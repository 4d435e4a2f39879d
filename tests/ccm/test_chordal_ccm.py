"""``metric.sparsity`` and ``metric.chordal``: banded metrics and clique-wise conditions.

Known answers: a linear chain with a constant, tridiagonal W has constant
condition matrices, for which the chordal decomposition is exact (Agler
et al. 1988), so the condition-number optimum is the same with and without
it. The cubic chain with a banded W and chordal conditions verifies, and
its certificate (the clique blocks padded into one Gram per condition) is
proved by the unchanged verifier; breaking one clique's block is caught.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json

import numpy as np
import pytest
import sympy as sp

from sosccm.ccm import System, synthesize
from sosccm.ccm.options import CCMOptions
from sosccm.ccm.program import CCMProgram
from sosccm.certificate import certificate_sha256, save_certificate
from sosccm.cli import main
from sosccm.errors import OptionError
from sosccm.systemfile import parse_system_dict
from sosccm.verify import check

BANDED = {"sparsity": {"bandwidth": 1}}
CHORDAL = {**BANDED, "chordal": True}


def cubic_chain(n: int) -> System:
    """x_i' = -x_i - x_i^3 + x_{i+1} (i < n), x_n' = u."""
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] - x[i] ** 3 + x[i + 1] for i in range(n - 1)] + [0]
    return System(x, [sp.Symbol("u")], f, [[0]] * (n - 1) + [[1]], name=f"chain{n}")


def linear_chain(n: int) -> System:
    """x_i' = -x_i + x_{i+1} (i < n), x_n' = u."""
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] + x[i + 1] for i in range(n - 1)] + [0]
    return System(x, [sp.Symbol("u")], f, [[0]] * (n - 1) + [[1]], name=f"lin{n}")


CUBIC = {"degree": 2, "rho_degree": 2, "lam": 0.5}


def test_banded_metric_has_its_structural_zeros_in_the_certificate():
    result = synthesize(cubic_chain(4), **BANDED, **CUBIC)
    assert result.verified, result.message
    W = result.certificate.W
    off_band = [W[i][j].coefficients for i in range(4) for j in range(4) if abs(i - j) > 1]
    assert off_band and not any(off_band)
    assert all(W[i][i].coefficients for i in range(4))


def test_chordal_program_splits_the_contraction_condition():
    opts = CCMOptions(**CHORDAL, **CUBIC)
    ccm = CCMProgram(cubic_chain(5), opts)
    c = ccm.constraints[ccm.form.condition]
    assert len(c.cliques) > 1
    dense = CCMProgram(cubic_chain(5), CCMOptions(**BANDED, **CUBIC))
    d = dense.constraints[dense.form.condition]
    assert max(blk.size for blk in c.s0_blocks) < d.gram.size
    assert c.union_basis.shape[0] == d.gram.size


def test_chordal_cubic_chain_verifies_from_the_file(tmp_path):
    result = synthesize(cubic_chain(4), **CHORDAL, **CUBIC)
    assert result.verified, result.message
    W = result.certificate.W
    assert not any(W[i][j].coefficients for i in range(4) for j in range(4) if abs(i - j) > 1)
    path = tmp_path / "chain4.cert.json"
    save_certificate(result.certificate, path)
    assert check(path).proved
    # Drop the last clique's own block (the rows of y_n): the Gram entries
    # are not data the verifier trusts (it projects them onto the identity
    # exactly), but the monomials only that block reaches are then a
    # residual nothing can absorb.
    doc = json.loads(path.read_text())
    k = next(i for i, c in enumerate(doc["constraints"]) if c["name"] == "contraction")
    sos = doc["constraints"][k]["sos"]
    basis = np.array(sos["basis"])
    nstates = len(result.certificate.states)
    keep = np.flatnonzero(basis[:, -1] == 0)
    assert 0 < keep.size < basis.shape[0] and basis.shape[1] == 2 * nstates
    tampered = copy.deepcopy(doc)
    tampered["constraints"][k]["sos"] = {
        "basis": basis[keep].tolist(),
        "gram": [[sos["gram"][r][s] for s in keep] for r in keep],
    }
    tampered["sha256"] = certificate_sha256(tampered)
    bad = tmp_path / "tampered.cert.json"
    bad.write_text(json.dumps(tampered))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["verify", str(path)]) == 0
        assert main(["verify", str(bad)]) == 1


def test_chordal_is_exact_for_constant_conditions():
    # Constant W (degree 0) and rho: every condition matrix is constant and banded.
    opts = {"degree": 0, "rho_degree": 0, "lam": 0.5, **BANDED}
    dense = synthesize(linear_chain(5), **opts)
    chordal = synthesize(linear_chain(5), chordal=True, **opts)
    assert dense.verified and chordal.verified, (dense.message, chordal.message)
    a, b = dense.optimum["solver_value"], chordal.optimum["solver_value"]
    assert b == pytest.approx(a, rel=1e-6, abs=1e-6)
    ccm = CCMProgram(linear_chain(5), CCMOptions(chordal=True, **opts))
    assert len(ccm.constraints[ccm.form.condition].cliques) > 1


BASE = {
    "name": "chain3",
    "states": ["x1", "x2", "x3"],
    "inputs": ["u"],
    "dynamics": {"x1": "-x1 - x1**3 + x2", "x2": "-x2 - x2**3 + x3", "x3": "0"},
    "input_matrix": [[0], [0], [1]],
    "metric": {"degree": 2, "rho_degree": 2, "sparsity": {"zeros": [["x3", "x1"]]}},
}


def test_system_file_keys_round_trip_and_errors_name_the_key():
    spec = parse_system_dict({**BASE, "metric": {**BASE["metric"], "chordal": True}})
    assert spec.options.sparsity == {"zeros": [["x1", "x3"]]} and spec.options.chordal
    again = parse_system_dict(spec.to_dict()).options
    assert again.sparsity == {"zeros": [["x1", "x3"]]} and again.chordal
    assert parse_system_dict({**BASE, "metric": {"degree": 2}}).options.sparsity is None
    bad = {**BASE, "metric": {"sparsity": {"bandwidth": 3}}}
    with pytest.raises(Exception, match=r"metric\.sparsity\.bandwidth: expected an integer 0\.\.2"):
        parse_system_dict(bad)
    with pytest.raises(OptionError, match="diagonal"):
        CCMOptions(sparsity={"zeros": [["x1", "x1"]]}).resolve(cubic_chain(3))
