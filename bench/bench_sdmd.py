"""Identification cost: SDMD (dim 5) against EDMD-101 on the same 6000-sample window.

    .venv/bin/python bench/bench_sdmd.py [--repeats 200]

Per call, median and p99 over repeats (the window comes from a Table I scenario):
  full refit   batch least squares on 6000 samples (SDMD: fit at a given alpha; EDMD: fit_edmd)
  multistep    the prediction-error refit (fit(..., method="multistep"): least squares, then
               Levenberg-Marquardt on the 100-step error), against the least-squares refit
  update       one recursive sliding-window update (add one sample; SDMD only: the O(1) path)
  model        solve the recursive normal equations for a model (SDMD)
  predict      one 100-step prediction (eq. 21, lift once)
Goals: SDMD update < 20 us per sample, full refit < 2 ms (issue 3); the best method's refit
< 5 ms (issue 15); ratio to EDMD-101 (or to the least-squares refit) printed.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from wfc_ros.core.edmd import fit_edmd  # noqa: E402
from wfc_ros.core.sdmd import RecursiveSdmd, fit  # noqa: E402
from wfc_ros.tools.table1 import draw_scenarios, simulate  # noqa: E402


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
    a = ap.parse_args()
    sc = draw_scenarios(1, seed=1)
    w, p = simulate(sc)
    w, p, v = w[:6100, 0], p[:6100, 0], sc.v_mps[:6100, 0]
    H = 6000
    u = np.column_stack([p[H - 1:H + 99], v[H - 1:H + 99]])
    sd = fit(w[:H], p[:H], v[:H], "paper", 0.02)
    ed = fit_edmd(w[:H], p[:H], v[:H])
    rec = RecursiveSdmd("paper", 0.02, window=H)
    for k in range(H):
        rec.add(w[k], p[k], v[k])
    it = iter(range(10 ** 9))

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
        ("recursive update, 1 sample", timed(update, a.repeats * 10), None),
        ("model from recursive sums", timed(rec.model, a.repeats), None),
        ("100-step prediction", timed(lambda: sd.predict(w[H - 1], v[H - 1], u), a.repeats),
         timed(lambda: ed.predict(w[H - 1], v[H - 1], u), a.repeats)),
    ]
    print("| call | SDMD median | SDMD p99 | peer (EDMD-101) median | peer p99 | peer/SDMD (median) |")
    print("|---|---|---|---|---|---|")
    for name, s, e in rows:
        fmt = lambda x: f"{x * 1e6:.1f} us" if x < 1e-3 else f"{x * 1e3:.2f} ms"  # noqa: E731
        es = (fmt(np.median(e)), fmt(np.percentile(e, 99)), f"{np.median(e) / np.median(s):.3g}x") if e is not None \
            else ("-", "-", "-")
        print(f"| {name} | {fmt(np.median(s))} | {fmt(np.percentile(s, 99))} | {es[0]} | {es[1]} | {es[2]} |")
    upd = rows[2][1]
    ok_m = np.median(rows[1][1]) < 5e-3
    ok_u = np.median(upd) < 20e-6
    ok_f = np.median(rows[0][1]) < 2e-3
    print(f"\ngoal: update < 20 us/sample: {'met' if ok_u else 'NOT met'} (median {np.median(upd) * 1e6:.1f} us); "
          f"full refit < 2 ms: {'met' if ok_f else 'NOT met'} (median {np.median(rows[0][1]) * 1e3:.2f} ms); "
          f"multistep refit < 5 ms: {'met' if ok_m else 'NOT met'} (median {np.median(rows[1][1]) * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
