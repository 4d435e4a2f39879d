"""Benchmark of the remainder enclosures of trigonometric models (issue 14).

Tightness: for each case the true supremum of the remainder ``|f - p|`` is
estimated by dense sampling (a lower estimate) and compared with the
rigorous enclosure of :func:`sosccm.ccm.taylor.sup_abs_bound` (an upper
bound). Cost: :func:`sosccm.ccm.remainder.polynomial_model` (fit and all
enclosures, synthesis side) and :func:`sosccm.verify.remainder.check_remainders`
(independent re-derivation) for PVTOL and the pendulum, medians of repeated runs.

Run ``python benchmarks/bench_remainder.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from fractions import Fraction

import numpy as np
import sympy

from sosccm.ccm.remainder import polynomial_model
from sosccm.ccm.taylor import sup_abs_bound
from sosccm.expression import parse_analytic_expression, parse_constant, rational_enclosure
from sosccm.verify.remainder import check_remainders

__all__ = ["main"]

PHI, VX, VZ, TH = sympy.symbols("phi vx vz th")
G = sympy.Rational(981, 100)


def _box(*texts: str) -> list[tuple[Fraction, Fraction]]:
    out = []
    for lo, hi in zip(texts[::2], texts[1::2], strict=True):
        out.append(
            (
                rational_enclosure(parse_constant(lo, "lo"), "lo")[0],
                rational_enclosure(parse_constant(hi, "hi"), "hi")[1],
            )
        )
    return out


def _sampled_sup(expr, symbols, box, per_axis: int) -> float:
    axes = [np.linspace(float(a), float(b), per_axis) for a, b in box]
    grid = np.meshgrid(*axes, indexing="ij")
    values = sympy.lambdify(symbols, expr, "numpy")(*grid)
    return float(np.max(np.abs(np.broadcast_to(values, grid[0].shape))))


def tightness_rows() -> list[tuple[str, int, float, float, int, float]]:
    """(case, degree, sampled sup, enclosure, boxes, seconds) per case."""
    rows = []
    pvtol_box = _box("-pi/3", "pi/3", "-2", "2", "-1", "1")
    cases = [
        ("sin(phi), |phi| <= pi/3", sympy.sin(PHI), [PHI], pvtol_box[:1], range(2, 9), 200_001)
    ]
    cases.append(
        ("sin(th), |th| <= 2.5", sympy.sin(TH), [TH], _box("-2.5", "2.5"), (4, 5, 6, 8), 200_001)
    )
    pvtol_terms = [
        ("vx cos(phi) - vz sin(phi)", VX * sympy.cos(PHI) - VZ * sympy.sin(PHI)),
        ("vx sin(phi) + vz cos(phi)", VX * sympy.sin(PHI) + VZ * sympy.cos(PHI)),
        ("-g sin(phi)", -G * sympy.sin(PHI)),
        ("-g cos(phi)", -G * sympy.cos(PHI)),
    ]
    for name, expr in pvtol_terms:
        cases.append((f"PVTOL {name}", expr, [PHI, VX, VZ], pvtol_box, (4, 6), 801))
    for name, expr, symbols, box, degrees, per_axis in cases:
        full_box = box + pvtol_box[len(box) :] if len(symbols) == 3 else box
        for degree in degrees:
            model = polynomial_model([expr] + list(symbols[1:]), symbols, full_box, degree=degree)
            error = sympy.expand(expr - model.fits[0])
            used = [k for k, s in enumerate(symbols) if error.has(s)]
            sub_symbols = [symbols[k] for k in used]
            sub_box = [full_box[k] for k in used]
            sampled = _sampled_sup(error, sub_symbols, sub_box, per_axis if len(used) == 1 else 401)
            start = time.perf_counter()
            bound = sup_abs_bound(
                error, sub_symbols, [b[0] for b in sub_box], [b[1] for b in sub_box]
            )
            seconds = time.perf_counter() - start
            rows.append((name, degree, sampled, float(bound.upper), bound.boxes, seconds))
    return rows


def _pvtol():
    names = ("x", "z", "phi", "vx", "vz", "phidot")
    symbols = {n: sympy.Symbol(n) for n in names}
    texts = (
        "vx*cos(phi) - vz*sin(phi)",
        "vx*sin(phi) + vz*cos(phi)",
        "phidot",
        "phidot*vz - g*sin(phi)",
        "-phidot*vx - g*cos(phi)",
        "0",
    )
    f = [parse_analytic_expression(t, symbols, "f", parameters={"g": G}).expr for t in texts]
    box = _box("-5", "5", "-5", "5", "-pi/3", "pi/3", "-2", "2", "-1", "1", "-pi/3", "pi/3")
    return f, [symbols[n] for n in names], box


def _pendulum():
    th, w = sympy.symbols("th w")
    f = [w, -sympy.sin(th) - w / 10]
    return f, [th, w], _box("-2.5", "2.5", "-3", "3")


def cost_rows(
    repeats: int, systems: tuple[str, ...] = ("PVTOL", "pendulum")
) -> list[tuple[str, int, int, float, float]]:
    """(system, degree, entries, synthesis median s, verification median s) of `systems`."""
    rows = []
    for name, system, degrees in [
        ("PVTOL", _pvtol(), (4, 5, 6)),
        ("pendulum", _pendulum(), (5, 7)),
    ]:
        if name not in systems:
            continue
        f, symbols, box = system
        for degree in degrees:
            synth, verify = [], []
            for _ in range(repeats):
                start = time.perf_counter()
                model = polynomial_model(f, symbols, box, degree=degree)
                synth.append(time.perf_counter() - start)
                trees, fits = model.true_trees(), model.exact_fits()
                start = time.perf_counter()
                report = check_remainders(trees, fits, model.box, model.d, model.D)
                verify.append(time.perf_counter() - start)
                if not report.ok:
                    raise SystemExit(f"{name} degree {degree}: {report.message}")
            rows.append(
                (
                    name,
                    degree,
                    len(model.entries),
                    statistics.median(synth),
                    statistics.median(verify),
                )
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"load average {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    print(
        f"\n{'case':34} {'deg':>3} {'sampled sup':>12} {'enclosure':>12} {'ratio':>7} {'boxes':>6} {'s':>7}"
    )
    for name, degree, sampled, upper, boxes, seconds in tightness_rows():
        print(
            f"{name:34} {degree:3d} {sampled:12.4e} {upper:12.4e} {upper / sampled:7.4f} {boxes:6d} {seconds:7.3f}"
        )
    print(
        f"\n{'system':10} {'deg':>3} {'entries':>7} {'fit+enclose s':>13} {'verify s':>9}   (medians of {args.repeats})"
    )
    for name, degree, entries, synth, verify in cost_rows(args.repeats):
        print(f"{name:10} {degree:3d} {entries:7d} {synth:13.3f} {verify:9.3f}")


if __name__ == "__main__":
    main()
