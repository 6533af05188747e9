"""The targets table of the coordination campaign (config/campaigns/coordination.yaml): per
scenario and metric, the best peer (every policy but the MPC and MPPT, which gives no support),
its mean, the MPC's, and the MPC minus that peer paired by seed (mean, 95 % Student t interval),
against the issue's target.

    .venv/bin/python experiments/coordination/summary.py DIR/campaign.json
"""
import json
import sys
from pathlib import Path

# metric, the better direction, the target's text, its test on (mpc mean, peer mean, paired stat)
TARGETS = (
    ("second_dip_depth_hz", min, "at least 50 % shallower",
     lambda m, p, d: m <= 0.5 * p),
    ("units_at_underspeed_protection", min, "0 where the best peer has any (else at most its)",
     lambda m, p, d: m == 0 if p > 0 else m <= p),
    ("nadir_hz", max, "interval lower end >= -2 mHz",
     lambda m, p, d: d["ci95"] is not None and d["ci95"][0] >= -0.002),
    ("rotor_speed_distortion_pu_per_s", min, "at most the best peer's",
     lambda m, p, d: d["mean_diff"] <= 0.0),
)
# (scale of the means, of the difference, unit of the means, of the difference)
SCALE = {"second_dip_depth_hz": (1e3, 1e3, "mHz", "mHz"), "nadir_hz": (1.0, 1e3, "Hz", "mHz"),
         "units_at_underspeed_protection": (1, 1, "turbines", "turbines"),
         "rotor_speed_distortion_pu_per_s": (1e3, 1e3, "1e-3 pu/s", "1e-3 pu/s")}


def main(path: str) -> None:
    r = json.loads(Path(path).read_text())
    pols = r["meta"]["spec"]["policies"]
    peers = [p for p in pols if p not in ("mpc", "mppt")]
    seeds = sorted({x["seed"] for x in r["runs"]})
    print(f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}).\n")
    print("| scenario | metric | best peer | peer | MPC | MPC - peer, paired | target | met |")
    print("|---|---|---|---|---|---|---|---|")
    for s in r["meta"]["spec"]["scenarios"]:
        res = r["results"][s]
        for metric, better, text, test in TARGETS:
            known = [p for p in peers if res[p][metric]["mean"] is not None]
            if not known or res["mpc"][metric]["mean"] is None:
                print(f"| {s} | {metric} | - | - | - | - | {text} | not defined |")
                continue
            best = better(known, key=lambda p: res[p][metric]["mean"])
            k, kd, unit, dunit = SCALE[metric]
            pm, mm = res[best][metric]["mean"], res["mpc"][metric]["mean"]
            d = r["paired"][s][f"mpc_vs_{best}"][metric]
            ci = f" [{kd * d['ci95'][0]:+.2f}, {kd * d['ci95'][1]:+.2f}]" if d["ci95"] else ""
            fmt = ".3f" if metric == "nadir_hz" else ".2f"
            print(f"| {s} | {metric} [{unit}] | {best} | {k * pm:{fmt}} | {k * mm:{fmt}} | "
                  f"{kd * d['mean_diff']:+.2f}{ci} {dunit} | {text} | {'yes' if test(mm, pm, d) else 'no'} |")
    print("\nMPC fallback steps per run (mean), and every policy's mean nadir [Hz] / gamma [1e-3 pu/s]:\n")
    print("| scenario | MPC fallbacks | " + " | ".join(pols) + " |")
    print("|---|---|" + "---|" * len(pols))
    for s in r["meta"]["spec"]["scenarios"]:
        res = r["results"][s]
        cells = [f"{res[p]['nadir_hz']['mean']:.3f} / {1e3 * res[p]['rotor_speed_distortion_pu_per_s']['mean']:.2f}"
                 for p in pols]
        print(f"| {s} | {res['mpc']['fallbacks']['mean']:.0f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
