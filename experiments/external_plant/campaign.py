"""The plant wfc_ros did not write, over plain DDS (issue 32): on each seed the example gateway
(docs/examples/plant_gateway.py) runs once on its local droop and once regulated by the
identification and MPC nodes on online models only; the two are paired by seed.

    .venv/bin/python experiments/external_plant/campaign.py --seeds 20 --first-seed 7 --out DIR

Writes DIR/external.json (every run's metrics, the models' and the plant's 10 s responses)
and prints the paired table: MPC minus droop (nadir, gamma), first QP step, models.
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402

from wfc_ros.core.stats import ci95  # noqa: E402
from wfc_ros.tools.external_plant import model_responses, run_external  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=7)
    ap.add_argument("--warmup", type=float, default=60.0)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--method", choices=("arx", "paper"), default="arx", help="the identification node's method")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rows, t0 = [], time.perf_counter()
    for seed in range(a.first_seed, a.first_seed + a.seeds):
        row = {"seed": seed}
        for policy, ctrl in (("droop", False), ("mpc", True)):
            r = run_external(out / f"seed{seed}_{policy}", seed, a.warmup, a.duration, controller=ctrl,
                             identification={"method": a.method})
            m = r["metrics"]
            row[policy] = {k: m.get(k) for k in ("nadir_hz", "nadir_time_s", "rotor_speed_distortion_pu_per_s",
                                                   "energy_not_produced_mwh", "min_rotor_speed_pu")}
            if ctrl:
                row[policy].update({k: m["mpc"].get(k) for k in ("first_qp_step_s", "first_full_qp_step_s",
                                                                  "models_accepted", "models_rejected", "fallbacks",
                                                                  "step_time_p99_s")})
                row[policy]["timeouts"] = len(r["record"]["timeouts"])
                row[policy]["model_responses_10s"] = model_responses(r["record"])
        rows.append(row)
        print(f"seed {seed}: nadir {1e3 * (row['mpc']['nadir_hz'] - row['droop']['nadir_hz']):+.1f} mHz, gamma "
              f"{100 * (row['mpc']['rotor_speed_distortion_pu_per_s'] / row['droop']['rotor_speed_distortion_pu_per_s'] - 1):+.1f} %, "
              f"first QP {row['mpc']['first_qp_step_s']:.1f} s ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    dn = [1e3 * (r["mpc"]["nadir_hz"] - r["droop"]["nadir_hz"]) for r in rows]
    gd = [r["droop"]["rotor_speed_distortion_pu_per_s"] for r in rows]
    dg = [r["mpc"]["rotor_speed_distortion_pu_per_s"] - r["droop"]["rotor_speed_distortion_pu_per_s"] for r in rows]
    resp = [x for r in rows for x in r["mpc"]["model_responses_10s"]]
    summary = {"seeds": [r["seed"] for r in rows], "method": a.method, "warmup_s": a.warmup, "duration_s": a.duration,
               "nadir_mpc_minus_droop_mhz": ci95(dn), "gamma_mpc_minus_droop_pu_per_s": ci95(dg),
               "gamma_droop_mean_pu_per_s": float(np.mean(gd)),
               "first_qp_step_s_max": max(r["mpc"]["first_qp_step_s"] for r in rows),
               "first_qp_step_s_median": float(np.median([r["mpc"]["first_qp_step_s"] for r in rows])),
               "first_full_qp_step_s_max": max((r["mpc"]["first_full_qp_step_s"] for r in rows
                                                if r["mpc"]["first_full_qp_step_s"] is not None), default=None),
               "seeds_never_all_modelled": [r["seed"] for r in rows if r["mpc"]["first_full_qp_step_s"] is None],
               "models_published": len(resp), "models_rejected_by_mpc": sum(r["mpc"]["models_rejected"] for r in rows),
               "models_not_slowing_the_rotor": sum(x[2] >= 0 for x in resp),
               "models_opposite_sign_to_the_plant": sum(x[3] is not None and x[3] < 0 <= x[2] for x in resp),
               "timeouts": sum(r["mpc"]["timeouts"] for r in rows), "wall_s": time.perf_counter() - t0}
    (out / "external.json").write_text(json.dumps({"summary": summary, "runs": rows}, indent=1, default=float) + "\n")
    (m, ci), (g, gci) = summary["nadir_mpc_minus_droop_mhz"], summary["gamma_mpc_minus_droop_pu_per_s"]
    base = summary["gamma_droop_mean_pu_per_s"]
    print(f"\nexternal plant, {len(rows)} seeds ({rows[0]['seed']}-{rows[-1]['seed']}), identification {a.method}, "
          f"online models only, MPC minus local droop (paired, 95 % Student t):")
    print("| target | measured |\n|---|---|")
    never, full = summary["seeds_never_all_modelled"], summary["first_full_qp_step_s_max"]
    print(f"| first QP step within 60 s | median {summary['first_qp_step_s_median']:.1f} s, at most "
          f"{summary['first_qp_step_s_max']:.1f} s; every group modelled by "
          f"{'-' if full is None else f'{full:.1f}'} s on {len(rows) - len(never)} of {len(rows)} seeds"
          f"{f' (never on seeds {never})' if never else ''} |")
    print(f"| wrong-sign models that reach the QP | {summary['models_not_slowing_the_rotor']} of {len(resp)} published "
          f"do not slow the rotor; {summary['models_opposite_sign_to_the_plant']} opposite to the plant's |")
    print(f"| MPC nadir >= droop's - 2 mHz | {m:+.1f} mHz [{ci[0]:+.1f}, {ci[1]:+.1f}] |")
    print(f"| MPC gamma <= droop's | {100 * g / base:+.1f} % [{100 * gci[0] / base:+.1f}, {100 * gci[1] / base:+.1f}] |")


if __name__ == "__main__":
    main()
