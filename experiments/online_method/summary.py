"""The table of an online campaign (experiments/online_method, config/campaigns/online.yaml):
per scenario, MPC minus droop (paired mean +/- 95 % half-width, Student t), when the QP first
ran and when every group had a model (the latest over the seeds), the models the QP took and
refused, and how many of those did not slow the rotor over 10 s.

    .venv/bin/python experiments/online_method/summary.py DIR/campaign.json
"""
import json
import sys
from pathlib import Path


def half(stat: dict) -> float:
    return 0.5 * (stat["ci95"][1] - stat["ci95"][0]) if stat["ci95"] else float("nan")


def latest(xs) -> str:
    known = [x for x in xs if x is not None]
    return f"{max(known):.1f}" if known else "-"


def main(path: str) -> None:
    r = json.loads(Path(path).read_text())
    runs = r["runs"]
    print("| scenario | nadir, MPC - droop [mHz] | gamma, MPC - droop [%] | first QP step [s] | "
          "every group modelled [s] | models taken | refused | not slowing the rotor |")
    print("|---|---|---|---|---|---|---|---|")
    for s in r["meta"]["spec"]["scenarios"]:
        p = r["paired"][s]["mpc_vs_droop"]
        dn, dg = p["nadir_hz"], p["rotor_speed_distortion_pu_per_s"]
        droop = r["results"][s]["droop"]["rotor_speed_distortion_pu_per_s"]["mean"]
        mp = [x for x in runs if x["scenario"] == s and x["policy"] == "mpc"]
        fq, ff = [x["first_qp_step_s"] for x in mp], [x["first_full_qp_step_s"] for x in mp]
        resp = [m[2] for x in mp for m in x.get("model_responses_10s", [])]
        print(f"| {s} | {1e3 * dn['mean_diff']:+.1f} ± {1e3 * half(dn):.1f} | "
              f"{100 * dg['mean_diff'] / droop:+.1f} ± {100 * half(dg) / droop:.1f} | "
              f"{latest(fq)} ({sum(x is None for x in fq)} never) | {latest(ff)} ({sum(x is None for x in ff)} never) | "
              f"{sum(x['models_accepted'] for x in mp)} | {sum(x['models_rejected'] for x in mp)} | "
              f"{sum(v >= 0 for v in resp)} |")
    print()
    for k, c in (r.get("compare") or {}).items():
        d, b = c["mpc"]["rotor_speed_distortion_pu_per_s"], k.split("_vs_")[1]
        base = r["results"][b]["mpc"]["rotor_speed_distortion_pu_per_s"]["mean"]
        print(f"- {k}: MPC gamma {100 * d['mean_diff'] / base:+.1f} % ± {100 * half(d) / base:.1f}; "
              f"nadir {1e3 * c['mpc']['nadir_hz']['mean_diff']:+.1f} ± {1e3 * half(c['mpc']['nadir_hz']):.1f} mHz")


if __name__ == "__main__":
    main(sys.argv[1])
