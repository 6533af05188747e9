"""Identification cost: SDMD (dim 5) against EDMD-101 on the same 6000-sample window.

    .venv/bin/python bench/bench_sdmd.py [--repeats 200]

Per call, median and p99 over repeats (the window comes from a Table I scenario):
  full refit   batch least squares on 6000 samples (SDMD: fit at a given alpha; EDMD: fit_edmd)
  multistep    the prediction-error refit (fit(..., method="multistep"): least squares, then
               Levenberg-Marquardt on the 100-step error), against the least-squares refit,
               and against scipy's least_squares (MINPACK's Levenberg-Marquardt, the same
               Jacobian, 30 evaluations) from the same start: the solver a user would pick
  update       one recursive sliding-window update (add one sample: the O(1) path; SDMD, and
               the ARX at 20 delays, wfc_ros.core.arx.RecursiveArx)
  model        solve the recursive normal equations for a model (SDMD)
  predict      one 100-step prediction (eq. 21, lift once)
With --solver-windows N, instead: this solver against MINPACK's on N windows of each
--solver-seeds (Table I's development scenarios), the objective each reaches and its time.

Goals: SDMD update < 20 us per sample, full refit < 2 ms (issue 3); the best method's refit
< 5 ms (issue 15); ratio to EDMD-101 (or to the least-squares refit) printed. BLAS runs on
--blas-threads threads (1: what a node gets on a shared machine).
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from wfc_ros.core.arx import RecursiveArx, fit_arx, pitch_regime, regime_name, select_arx  # noqa: E402
from wfc_ros.core.edmd import fit_edmd  # noqa: E402
from wfc_ros.core import sdmd  # noqa: E402
from wfc_ros.core.sdmd import RecursiveSdmd, fit  # noqa: E402
from wfc_ros.tools.table1 import draw_scenarios, simulate, simulate_dispatch  # noqa: E402
from sim_nodes.dfig import DfigParams  # noqa: E402


def minpack_multistep(model, omega, p_ref, v, max_nfev=30):
    """The peer: the same objective and Jacobian as sdmd.refine_multistep, solved by scipy's
    least_squares(method="lm") (MINPACK), scaled by the Jacobian (x_scale="jac")."""
    from scipy.optimize import least_squares
    z0, U, Y = sdmd.multistep_problem(model, omega, p_ref, v)
    n = model.A.shape[0]
    shape = (n, n + model.B.shape[1])

    def residuals(th):
        with np.errstate(all="ignore"):
            r = sdmd._trajectory(th.reshape(shape), z0, U)[1] - Y
        return np.nan_to_num(r.ravel(), nan=1e6, posinf=1e6, neginf=-1e6)

    def jacobian(th):
        J = sdmd._jacobian(th.reshape(shape), sdmd._trajectory(th.reshape(shape), z0, U)[0])
        return J.transpose(1, 2, 0, 3).reshape(-1, th.size)

    th0 = np.hstack([model.A, model.B]).ravel()
    th = least_squares(residuals, th0, jac=jacobian, method="lm", x_scale="jac", max_nfev=max_nfev).x.reshape(shape)
    return sdmd.SdmdModel(th[:, :n], th[:, n:], model.observables, model.alpha)


def objective(model, omega, p_ref, v):
    """What the multi-step fit minimises: the squared 100-step omega errors from its starts."""
    z0, U, Y = sdmd.multistep_problem(model, omega, p_ref, v)
    return float(((sdmd._trajectory(np.hstack([model.A, model.B]), z0, U)[1] - Y) ** 2).sum())


def compare_solvers(n, seeds):
    print("| seed | window | least-squares start / MINPACK | this solver / MINPACK | MINPACK (s) | this solver (s) |")
    print("|---|---|---|---|---|---|")
    ratios, times = [], []
    for seed in seeds:
        sc = draw_scenarios(n, seed=seed)
        W, P = simulate(sc)
        for j in range(n):
            w, p, v = W[:6000, j], P[:6000, j], sc.v_mps[:6000, j]
            ls = fit(w, p, v, "paper", sdmd.select_alpha(w, p, v, "paper")[0])
            t = time.perf_counter()
            peer = minpack_multistep(ls, w, p, v)
            t_peer = time.perf_counter() - t
            t = time.perf_counter()
            ms = sdmd.refine_multistep(ls, w, p, v)
            t_ms = time.perf_counter() - t
            c_peer = objective(peer, w, p, v)
            ratios.append(objective(ms, w, p, v) / c_peer)
            times.append((t_peer, t_ms))
            start = objective(ls, w, p, v) / c_peer
            print(f"| {seed} | {j} | {start:.3g} | {ratios[-1]:.3f} | {t_peer:.2f} | {t_ms:.2f} |", flush=True)
    t = np.array(times)
    print(f"\nthis solver / MINPACK: objective median {np.median(ratios):.3f}, lower on {sum(r < 1 for r in ratios)} "
          f"of {len(ratios)}, worst {max(ratios):.3f}; time median {np.median(t[:, 1]):.2f} s against "
          f"{np.median(t[:, 0]):.2f} s ({np.median(t[:, 0]) / np.median(t[:, 1]):.2f}x)")


def timed(fn, repeats):
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--blas-threads", type=int, default=1)
    ap.add_argument("--solver-windows", type=int, default=0)
    ap.add_argument("--solver-seeds", type=int, nargs="+", default=[2, 3])
    a = ap.parse_args()
    from threadpoolctl import threadpool_limits
    threadpool_limits(a.blas_threads)
    if a.solver_windows:
        return compare_solvers(a.solver_windows, a.solver_seeds)
    sc = draw_scenarios(1, seed=1)
    pitch = {"theta": None}
    w, p = simulate_dispatch(DfigParams(), sc.v_mps, sc.dp_pu, sc.cap_pu, record=pitch)
    w, p, v, th = w[:6100, 0], p[:6100, 0], sc.v_mps[:6100, 0], pitch["theta"][:6100, 0]
    H = 6000
    u = np.column_stack([p[H - 1:H + 99], v[H - 1:H + 99]])
    sd = fit(w[:H], p[:H], v[:H], "paper", 0.02)
    ed = fit_edmd(w[:H], p[:H], v[:H])
    rec = RecursiveSdmd("paper", 0.02, window=H)
    for k in range(H):
        rec.add(w[k], p[k], v[k])
    it = iter(range(10 ** 9))
    # the identification node's: the rows of the latest sample's pitch regime
    rarx = RecursiveArx(20, window=H, regime=regime_name(bool(pitch_regime(th[H - 1]))))
    for k in range(H):
        rarx.add(w[k], p[k], v[k], th[k])
    it_arx = iter(range(10 ** 9))

    def update_arx():
        k = next(it_arx) % 100
        rarx.add(w[H + k], p[H + k], v[H + k], th[H + k])

    def update():
        k = next(it) % 100
        rec.add(w[H + k], p[H + k], v[H + k])

    n_fit = max(20, a.repeats // 5)
    rows = [
        ("full refit, 6000 samples", timed(lambda: fit(w[:H], p[:H], v[:H], "paper", 0.02), n_fit),
         timed(lambda: fit_edmd(w[:H], p[:H], v[:H]), n_fit)),
        ("multistep refit, 6000 samples (peer: least squares)",
         timed(lambda: fit(w[:H], p[:H], v[:H], "paper", 0.02, method="multistep"), 5),
         timed(lambda: fit(w[:H], p[:H], v[:H], "paper", 0.02), n_fit)),
        ("multistep refit, 6000 samples (peer: scipy least_squares, MINPACK)",
         timed(lambda: sdmd.refine_multistep(sd, w[:H], p[:H], v[:H]), 5),
         timed(lambda: minpack_multistep(sd, w[:H], p[:H], v[:H]), 5)),
        ("ARX refit, 6000 samples, 20 delays (peer: eq. 20 least squares)",
         timed(lambda: fit_arx(w[:H], p[:H], v[:H], 20), n_fit),
         timed(lambda: fit(w[:H], p[:H], v[:H], "paper", 0.02), n_fit)),
        ("ARX window and delays by holdout, 12 candidates (peer: eq. 20 least squares)",
         timed(lambda: select_arx(w[:H], p[:H], v[:H], pitch_deg=th[:H]), max(5, n_fit // 4)),
         timed(lambda: fit(w[:H], p[:H], v[:H], "paper", 0.02), n_fit)),
        ("recursive update, 1 sample", timed(update, a.repeats * 10), None),
        ("model from recursive sums", timed(rec.model, a.repeats), None),
        ("100-step prediction", timed(lambda: sd.predict(w[H - 1], v[H - 1], u), a.repeats),
         timed(lambda: ed.predict(w[H - 1], v[H - 1], u), a.repeats)),
        ("ARX recursive update, 1 sample, 20 delays", timed(update_arx, a.repeats * 10), None),
        ("ARX model from recursive sums, 20 delays", timed(rarx.model, a.repeats), None),
    ]
    print("| call | SDMD median | SDMD p99 | peer (EDMD-101) median | peer p99 | peer/SDMD (median) |")
    print("|---|---|---|---|---|---|")
    for name, s, e in rows:
        fmt = lambda x: f"{x * 1e6:.1f} us" if x < 1e-3 else f"{x * 1e3:.2f} ms"  # noqa: E731
        es = (fmt(np.median(e)), fmt(np.percentile(e, 99)), f"{np.median(e) / np.median(s):.3g}x") if e is not None \
            else ("-", "-", "-")
        print(f"| {name} | {fmt(np.median(s))} | {fmt(np.percentile(s, 99))} | {es[0]} | {es[1]} | {es[2]} |")
    upd = rows[5][1]
    ok_m = np.median(rows[1][1]) < 5e-3
    ok_u = np.median(upd) < 20e-6
    ok_f = np.median(rows[0][1]) < 2e-3
    ok_a = np.median(rows[3][1]) < 5e-3
    ok_ua = np.median(rows[8][1]) < 20e-6
    print(f"\ngoal: update < 20 us/sample: {'met' if ok_u else 'NOT met'} (median {np.median(upd) * 1e6:.1f} us); "
          f"full refit < 2 ms: {'met' if ok_f else 'NOT met'} (median {np.median(rows[0][1]) * 1e3:.2f} ms); "
          f"multistep refit < 5 ms: {'met' if ok_m else 'NOT met'} (median {np.median(rows[1][1]) * 1e3:.0f} ms); "
          f"ARX refit < 5 ms: {'met' if ok_a else 'NOT met'} (median {np.median(rows[3][1]) * 1e3:.2f} ms); "
          f"ARX update < 20 us: {'met' if ok_ua else 'NOT met'} (median {np.median(rows[8][1]) * 1e6:.1f} us); "
          f"BLAS threads {a.blas_threads}")
    score = lambda m: objective(m, w[:H], p[:H], v[:H])  # noqa: E731
    peer = minpack_multistep(sd, w[:H], p[:H], v[:H])
    ms = sdmd.refine_multistep(sd, w[:H], p[:H], v[:H])
    print(f"multistep objective on the window, least-squares start / this solver / MINPACK's: "
          f"{score(sd):.4g} / {score(ms):.4g} / {score(peer):.4g}")


if __name__ == "__main__":
    main()
