"""Phase portrait of the certified van der Pol limit cycle (docs/images/van_der_pol_cycle.png).

Run from the repository root: synthesises examples/systems/van_der_pol_cycle.yaml,
verifies it, and draws the region R (its two boundaries), the orbit, a few
solutions from R, and the metric's ellipses {dx : dx' M(x) dx <= c} along the
orbit (M = W^-1, c chosen for legibility).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from sosccm.ccm import synthesize  # noqa: E402
from sosccm.codegen import load_metric_module, write_metric_module  # noqa: E402
from sosccm.systemfile import load_system_file  # noqa: E402
from sosccm.verify import check  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def _vdp(t, s):
    return [s[1], (1 - s[0] ** 2) * s[1] - s[0]]


def main() -> None:
    spec = load_system_file(ROOT / "examples/systems/van_der_pol_cycle.yaml")
    result = synthesize(spec.to_system(), spec.to_options())
    report = check(result.certificate)
    assert report.proved, report.message
    with tempfile.TemporaryDirectory() as folder:
        module = load_metric_module(write_metric_module(result.certificate, folder, report))
        lo, hi = np.asarray(module.DOMAIN_BOX, float)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 400), np.linspace(lo[1], hi[1], 400))
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        inside = module.in_domain(pts).reshape(gx.shape)
        fig, ax = plt.subplots(figsize=(6.5, 6.5))
        ax.contourf(gx, gy, inside, levels=[0.5, 1.5], colors=["#dbe9f6"])
        ax.contour(gx, gy, inside, levels=[0.5], colors=["#3b6ea5"], linewidths=1)
        sol = solve_ivp(_vdp, (0, 60), [2.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True)
        orbit = sol.sol(np.linspace(40, 40 + 6.6633, 600)).T
        rng = np.random.default_rng(0)
        starts = pts[inside.ravel()][rng.choice(int(inside.sum()), 6, replace=False)]
        for x0 in starts:
            s = solve_ivp(_vdp, (0, 12), x0, rtol=1e-9, atol=1e-11, dense_output=True)
            path = s.sol(np.linspace(0, 12, 600)).T
            ax.plot(path[:, 0], path[:, 1], color="0.6", lw=0.7)
            ax.plot(*x0, "o", color="0.4", ms=3)
        ax.plot(orbit[:, 0], orbit[:, 1], color="#c0392b", lw=2, label="limit cycle (T = 6.663)")
        theta = np.linspace(0, 2 * np.pi, 60)
        circle = np.stack([np.cos(theta), np.sin(theta)])
        for x in orbit[::40]:
            w = module.W(x)
            vals, vecs = np.linalg.eigh(w)
            ellipse = vecs @ np.diag(np.sqrt(vals / vals.max())) @ circle * 0.25
            ax.plot(x[0] + ellipse[0], x[1] + ellipse[1], color="#27ae60", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_title("van der Pol (mu = 1): certified region R, orbit, metric ellipses")
        ax.legend(loc="upper right", fontsize=8)
        out = ROOT / "docs/images/van_der_pol_cycle.png"
        fig.savefig(out, dpi=110, bbox_inches="tight")
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
