"""Benchmark of the runtime tracking controller (not a test).

Times one control step along a closed-loop run (warm-started geodesic,
straight line, min-norm) on 3- and 6-state non-constant polynomial CCMs,
and studies how tracking changes when the geodesic gets only a few Newton
iterations per step (the dynamic realisation).

The metrics are the chain-of-integrators CCMs (in polynomial coordinates)
of ``tests/runtime/runtime_fixtures.py``, turned into certificates with
exact polynomials and generated as metric modules (``chain_module``), so
the times are those of real generated code (the module's own costs are
printed separately); and a metric synthesised at start for the seed's
3-state system (``ccm3``, as in ``tests/runtime/test_ccm3_closed_loop.py``;
under a second), verified, generated and imported. The chain modules are
CCMs by construction, not SOS certificates, so they say ``VERIFIED =
False`` and the controller tests ``W``'s Cholesky factor at every step;
for the verified ``ccm3`` on its box the certificate proves ``W`` positive
definite and that test is skipped.

Run: ``python benchmarks/bench_runtime.py`` (``--timing``: the step times only;
``--explicit``: only the explicit law's row).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

# Small-matrix work: a multi-threaded BLAS only adds synchronisation (and on
# a loaded 2-core machine made 6-state steps 5x slower). Set before numpy.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sosccm.runtime import (  # noqa: E402
    CCMController,
    Reference,
    generate_reference,
    path_image_control,
    simulate_tracking,
)


def _load(relative, name):
    spec = importlib.util.spec_from_file_location(name, ROOT / relative)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FIX = _load("tests/runtime/runtime_fixtures.py", "runtime_fixtures")
# Exact polynomial algebra and certificate documents of the codegen tests.
CERT = _load("tests/codegen/codegen_fixtures.py", "codegen_fixtures")
LAM = 0.5
DT, T_END = 0.02, 6.0
_MODULES = tempfile.TemporaryDirectory(prefix="bench_runtime_")


def chain_module(base, name):
    """A chain fixture as a generated metric module, through a certificate.

    ``x = psi(z)`` is polynomial with a polynomial inverse, so ``W(x) = J W_z
    J'``, ``f(x) = J A_z z(x)`` and ``B = J B_z`` (constant: no coordinate
    has the last state as parent) are exact polynomials once the float
    ``W_z`` and couplings are read as exact binary fractions. The module says
    ``VERIFIED = False``: the fixture is a CCM by construction, not by an SOS
    certificate, so the controller also tests ``W``'s Cholesky factor at
    every step, as it does for any unverified module.
    """
    from sosccm.certificate import load_certificate
    from sosccm.codegen import load_metric_module, write_metric_module

    n = base.NSTATES
    exact = [CERT.const(Fraction(float(c)), n) for c in base.c]
    z = [CERT.var(0, n)]
    for i in range(1, n):
        zp = z[base.parents[i]]
        z.append(CERT.add(CERT.var(i, n), CERT.mul(CERT.scale(-1, exact[i]), zp, zp)))
    J = [[CERT.const(int(i == j), n) for j in range(n)] for i in range(n)]
    for i in range(1, n):
        J[i][base.parents[i]] = CERT.mul(CERT.scale(2, exact[i]), z[base.parents[i]])
    Wz = 0.5 * (base.Wz + base.Wz.T)
    JWz = [
        [CERT.add(*[CERT.scale(Fraction(float(Wz[k, j])), J[i][k]) for k in range(n)])
         for j in range(n)]
        for i in range(n)
    ]  # fmt: skip
    W = [[CERT.add(*[CERT.mul(JWz[i][k], J[j][k]) for k in range(n)]) for j in range(n)]
         for i in range(n)]  # fmt: skip
    zdot = [CERT.add(*[CERT.scale(Fraction(float(base.Az[i, k])), z[k]) for k in range(n)])
            for i in range(n)]  # fmt: skip
    f = [CERT.add(*[CERT.mul(J[i][k], zdot[k]) for k in range(n)]) for i in range(n)]
    B = [[CERT.const(int(i == n - 1), n)] for i in range(n)]
    doc = CERT.document(
        name,
        list(base.STATE_NAMES),
        ["u"],
        f,
        B,
        W,
        rho=CERT.const(Fraction(float(base.rho_value)), n),
        domain={"kind": "global"},
        halfwidth=["1"] * n,
        alpha2=None,
    )
    path = write_metric_module(load_certificate(doc), _MODULES.name)
    return load_metric_module(path)


def systems():
    """(name, metric, exact fixture, initial reference state, initial offset)."""
    base3 = FIX.ChainCCM(3, [0.5, 0.8], lam=LAM)
    base6 = FIX.ChainCCM(6, [0.5, 0.4, 0.3, 0.6, 0.5], parents=[0, 1, 0, 3, 1], lam=LAM)
    return [
        ("3-state", chain_module(base3, "chain3"), base3, [0.8, -0.4, 0.3], [-0.4, 0.3, 0.4]),
        (
            "6-state",
            chain_module(base6, "chain6"),
            base6,
            [0.5, -0.3, 0.2, 0.4, -0.2, 0.1],
            [-0.2, 0.2, 0.1, -0.2, 0.2, -0.1],
        ),
    ]


def synthesised_ccm3(folder):
    """Synthesise, verify and import the seed's 3-state metric (None if unavailable)."""
    try:
        import sympy as sp

        from sosccm import Box
        from sosccm.ccm import System, synthesize
        from sosccm.codegen import load_metric_module, write_metric_module
    except ImportError as exc:
        print(f"# ccm3 rows skipped: {exc}", file=sys.stderr)
        return None
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u")
    system = System(
        [x1, x2, x3],
        [u],
        [-x1 + x3, x1**2 - x2 - 2 * x1 * x3 + x3, -x2],
        [[0], [0], [1]],
        domain=Box([x1, x2, x3], [-2] * 3, [2] * 3),
        name="ccm3",
    )
    t = time.perf_counter()
    result = synthesize(system, degree=2, rho_degree=2, lam=0.5, max_condition=100)
    elapsed = time.perf_counter() - t
    print(f"# ccm3 synthesised in {elapsed:.1f} s, verified: {result.verified}", file=sys.stderr)
    path = write_metric_module(result.certificate, folder, report=result.verification)
    return load_metric_module(path)


def explicit_ccm3(folder):
    """The seed's 3-state system with a proved explicit law (examples/systems/ccm3_explicit.yaml)."""
    try:
        from sosccm.ccm import synthesize
        from sosccm.codegen import load_metric_module, write_metric_module
        from sosccm.systemfile import load_system_file
    except ImportError as exc:
        print(f"# explicit rows skipped: {exc}", file=sys.stderr)
        return None
    spec = load_system_file(ROOT / "examples/systems/ccm3_explicit.yaml")
    t = time.perf_counter()
    result = synthesize(spec.to_system(), spec.to_options())
    elapsed = time.perf_counter() - t
    print(f"# ccm3 explicit law: {elapsed:.1f} s, verified: {result.verified}", file=sys.stderr)
    if "explicit" not in result.certificate.extensions:
        print("# explicit rows skipped: stage 2 gave no proved law", file=sys.stderr)
        return None
    path = write_metric_module(result.certificate, folder, report=result.verification)
    return load_metric_module(path)


def reference_for(metric, x0_ref, timepts):
    # A feasible, bounded reference: a closed-loop run towards the origin.
    # Its inputs are held between samples, so it is exactly feasible for
    # the zero-order-hold plant.
    n, m = metric.NSTATES, metric.NINPUTS
    zeros = (np.zeros((timepts.size, n)), np.zeros((timepts.size, m)))
    run = simulate_tracking(metric, CCMController(metric, "line"), zeros, x0_ref, timepts)
    return Reference(timepts, run.states, run.inputs)


class Timed:
    """Controller wrapper that records the wall time of each control step."""

    def __init__(self, ctrl):
        self.ctrl, self.times = ctrl, []

    def control(self, x, x_ref, u_ref):
        t = time.perf_counter()
        u = self.ctrl.control(x, x_ref, u_ref)
        self.times.append(time.perf_counter() - t)
        return u

    @property
    def last_diagnostics(self):
        return self.ctrl.last_diagnostics


def module_cost(metric, nnodes, repeats=2000):
    pts = np.random.default_rng(0).normal(size=(nnodes, metric.NSTATES)) * 0.3
    out = {}
    for name in ("W", "dW_dx", "W_and_dW_dx", "B", "rho", "W_rho_B"):
        fn = getattr(metric, name, None)
        if fn is None:
            continue
        fn(pts)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn(pts)
            times.append(time.perf_counter() - t)
        out[name] = np.median(times) * 1e6
    return out


MODES = (
    ("geodesic", {}),
    ("line", {}),
    ("line", {"line_nodes": 7}),
    ("min_norm", {}),
)


REPEATS = 5  # closed-loop runs per mode: the host's speed drifts by 20 % between runs


def step_times(metric, configs, ref, x0, timepts, repeats=REPEATS):
    """Control-step times of closed-loop runs, microseconds, per controller config.

    `configs` is a sequence of ``(mode, options)``. The configurations take
    turns, `repeats` rounds, so that a slow spell of the host hits them all
    alike. Returns, per config, the median over runs of each run's median,
    the 99th percentile of all steps, the lowest and highest run median,
    and the step count.
    """
    medians = [[] for _ in configs]
    steps = [[] for _ in configs]
    for _ in range(repeats):
        for k, (mode, options) in enumerate(configs):
            timed = Timed(CCMController(metric, mode, **options))
            simulate_tracking(metric, timed, ref, x0, timepts)
            ts = np.array(timed.times[5:]) * 1e6  # drop the cold start
            medians[k].append(np.median(ts))
            steps[k].append(ts)
    out = []
    for meds, runs in zip(medians, steps, strict=True):
        runs = np.concatenate(runs)
        out.append((np.median(meds), np.percentile(runs, 99), min(meds), max(meds), runs.size))
    return out


def _time_modes(name, metric, ref, x0, timepts):
    rows = []
    for (mode, options), (med, p99, lo, hi, count) in zip(
        MODES, step_times(metric, MODES, ref, x0, timepts), strict=True
    ):
        label = mode + "".join(f" {k}={v}" for k, v in options.items())
        rows.append((name, label, med, p99, f"{lo:.0f}-{hi:.0f}", count))
    cost = module_cost(metric, CCMController(metric).geodesic.nnodes)
    rows.append((name, "module (11 nodes)", cost, None, None, None))
    return rows


def timing_cases(timepts):
    """(name, metric, reference, initial state) of every timed closed loop."""
    cases = []
    for name, metric, _, x0_ref, offset in systems():
        ref = reference_for(metric, x0_ref, timepts)
        cases.append((name, metric, ref, np.asarray(x0_ref) + np.asarray(offset)))
    ccm3 = synthesised_ccm3(_MODULES.name)
    if ccm3 is not None:
        # The test's reference: u* = 0.3 sin(t) from near 0.
        ref = generate_reference(ccm3, lambda t: [0.3 * np.sin(t)], [0.1, -0.1, 0.05], timepts)
        cases.append(("ccm3", ccm3, ref, ref.states[0] + np.array([-0.4, 0.3, 0.4])))
    return cases


def timing_table():
    timepts = np.arange(0, T_END + 1e-9, DT)
    rows = []
    for name, metric, ref, x0 in timing_cases(timepts):
        rows += _time_modes(name, metric, ref, x0, timepts)
    return rows


def _label(budget):
    return "full(20)" if budget == 20 else str(budget)


def budget_table(dt):
    timepts = np.arange(0, T_END + 1e-9, dt)
    rows = []
    for name, metric, exact, x0_ref, offset in systems():
        ref = reference_for(metric, x0_ref, timepts)
        x0 = np.asarray(x0_ref) + np.asarray(offset)
        for mode in ("geodesic", "min_norm"):
            for budget in (0, 1, 2, 5, 20):
                ctrl = CCMController(metric, mode, max_iter=budget)
                try:
                    with np.errstate(all="ignore"):
                        res = simulate_tracking(metric, ctrl, ref, x0, timepts)
                except FloatingPointError as exc:
                    # Sampled-data loop lost stability (the CCM bound is for
                    # continuous-time feedback, not for a long hold).
                    rows.append((name, dt, mode, _label(budget), str(exc)))
                    continue
                e_true = np.array(
                    [exact.energy(r, x) for r, x in zip(ref.states, res.states, strict=True)]
                )
                gap = np.max(np.abs(res.energies[1:] - e_true[1:]) / e_true[1:])
                bound = e_true[0] * np.exp(-2 * LAM * timepts)
                rows.append(
                    (
                        name,
                        dt,
                        mode,
                        _label(budget),
                        res.tracking_error[-1],
                        e_true[-1],
                        e_true[-1] / bound[-1],
                        bool(np.all(e_true <= bound * (1 + 1e-3))),
                        gap,
                        np.mean([d.iterations for d in res.diagnostics]),
                    )
                )
    return rows


def path_image_step_times(metric, ref, x0, horizon, repeats=REPEATS):
    """Per-step cost of ``path_image_control``, microseconds: open loop and hybrid.

    A step is the path integral on the 11 path nodes plus one RK4 step of
    every node (and, for the hybrid, a warm-started geodesic to the
    measured state and the correction). Each run's wall time is divided by
    its step count, so the initial geodesic is amortised over the run. The
    open loop never reads the plant, so it is run with a plant that costs
    nothing (``xdot = 0``); the hybrid measures the model plant, whose one
    RK4 step per sample is included. Returns ``(label, median, lowest,
    highest, steps)`` per variant, over `repeats` runs taken in turns.
    """
    idle = np.zeros(metric.NSTATES)
    variants = (
        ("path image, open loop", {"plant": lambda t, x, u: idle}),
        ("path image, hybrid", {"corrective": True}),
    )
    per_step = [[] for _ in variants]
    steps = round(horizon / DT)
    for _ in range(repeats):
        for k, (_, options) in enumerate(variants):
            t = time.perf_counter()
            path_image_control(metric, x0, ref, horizon, DT, **options)
            per_step[k].append((time.perf_counter() - t) / steps * 1e6)
    return [
        (label, np.median(ts), min(ts), max(ts), steps)
        for (label, _), ts in zip(variants, per_step, strict=True)
    ]


def explicit_row() -> None:
    """The row ``ccm3 explicit``: the explicit law's step along closed-loop runs."""
    explicit = explicit_ccm3(_MODULES.name)
    if explicit is None:
        return
    # The explicit law u = u_ref + k(x) - k(x_ref): no path (goal < 5 us).
    timepts = np.arange(0, T_END + 1e-9, DT)
    ref = generate_reference(explicit, lambda t: [0.3 * np.sin(t)], [0.1, -0.1, 0.05], timepts)
    x0 = ref.states[0] + np.array([-0.4, 0.3, 0.4])
    [(med, p99, lo, hi, count)] = step_times(explicit, (("explicit", {}),), ref, x0, timepts)
    spread = f"{lo:.1f}-{hi:.1f}"
    print(f"{'ccm3':8} {'explicit':22} {med:9.1f} {p99:9.1f} {spread:>9} {count:6d}")
    # The same step in a tight loop (warm caches): one in-domain pair, 5 x 4000 calls.
    ctrl = CCMController(explicit, "explicit")
    x, x_ref, u_ref = x0 * 0.5, ref.states[50].copy(), ref.inputs[50].copy()
    medians, steps = [], []
    for _ in range(REPEATS):
        ts = []
        for _ in range(4000):
            t = time.perf_counter()
            ctrl.control(x, x_ref, u_ref)
            ts.append(time.perf_counter() - t)
        ts = np.array(ts) * 1e6
        medians.append(np.median(ts))
        steps.append(ts)
    assert ctrl.last_diagnostics.guaranteed
    runs = np.concatenate(steps)
    spread = f"{min(medians):.1f}-{max(medians):.1f}"
    med, p99 = np.median(medians), np.percentile(runs, 99)
    print(
        f"{'ccm3':8} {'explicit (tight loop)':22} {med:9.1f} {p99:9.1f} {spread:>9} {runs.size:6d}"
    )


def main() -> None:
    if "--explicit" in sys.argv:  # only the explicit law's row
        explicit_row()
        return
    print(
        f"control-step time along {REPEATS} closed-loop runs (dt = {DT}, {T_END} s), "
        "microseconds: median of the run medians, p99 of all steps, range of the run medians"
    )
    print(f"{'system':8} {'mode':22} {'median':>9} {'p99':>9} {'range':>9} {'steps':>6}")
    for name, mode, med, p99, spread, count in timing_table():
        if p99 is None:
            costs = "  ".join(f"{k} {v:.0f}" for k, v in med.items())
            print(f"{name:8} {mode:22} {costs}")
        else:
            print(f"{name:8} {mode:22} {med:9.0f} {p99:9.0f} {spread:>9} {count:6d}")
    ccm3 = synthesised_ccm3(_MODULES.name)
    if ccm3 is not None:
        timepts = np.arange(0, T_END + 1e-9, DT)
        ref = generate_reference(ccm3, lambda t: [0.3 * np.sin(t)], [0.1, -0.1, 0.05], timepts)
        x0 = ref.states[0] + np.array([-0.4, 0.3, 0.4])
        for label, med, lo, hi, count in path_image_step_times(ccm3, ref, x0, T_END):
            print(f"{'ccm3':8} {label:22} {med:9.0f} {'':>9} {f'{lo:.0f}-{hi:.0f}':>9} {count:6d}")
    explicit_row()
    if "--timing" in sys.argv:
        return
    print()
    print("per-step geodesic budget (max_iter) vs tracking; energies are exact geodesic energies")
    print("(E/bound = E(T) / (E(0) exp(-2 LAMBDA T)); 'path gap' = max relative excess of the")
    print(" controller's path energy over the geodesic energy; max_iter 0 = the line, carried)")
    header = (
        f"{'system':8} {'dt':>5} {'mode':9} {'max_iter':>8} {'|e(T)|':>9} {'E(T)':>9} "
        f"{'E/bound':>8} {'bound ok':>8} {'path gap':>9} {'mean it':>7}"
    )
    print(header)
    for dt in (DT, 0.1):
        for row in budget_table(dt):
            if len(row) == 5:
                print(f"{row[0]:8} {row[1]:5.2f} {row[2]:9} {row[3]:>8} diverged: {row[4]}")
                continue
            name, step, mode, budget, err, e_end, ratio, ok, gap, its = row
            print(
                f"{name:8} {step:5.2f} {mode:9} {budget:>8} {err:9.2e} {e_end:9.2e} "
                f"{ratio:8.2e} {ok!s:>8} {gap:9.1e} {its:7.2f}"
            )


if __name__ == "__main__":
    main()
