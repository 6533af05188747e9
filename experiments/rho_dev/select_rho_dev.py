"""rho_dev on development seeds: the MPC's gamma (eq. 31 from the event on), its detrended
form and its nadir for each candidate, in-process, on the paper's scenario with seeds other
than the evaluation seed 1. Models are fitted once per seed and shared by the candidates. Each
candidate is every unit's rho_dev, with a reserve or without (rho_dev and rho_dev_reserve).

    python experiments/rho_dev/select_rho_dev.py [--seeds 2 3 4 5 6] [--rho 0.1 0.3 1 3 10] [--set speed_control=static]
        [--scenario config/damped_grid.yaml]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.stats import mean_half_width  # noqa: E402
from wfc_ros.core.metrics import mpc_summary, run_metrics  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[2, 3, 4, 5, 6])
    ap.add_argument("--rho", type=float, nargs="+", default=[0.1, 0.3, 1.0, 3.0, 10.0])
    ap.add_argument("--kdf", type=float, default=0.2)
    ap.add_argument("--scenario", default=str(ROOT / "config" / "paper_case.yaml"),
                    help="scenario file (default: the paper's case)")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="scenario overrides for every plant node (YAML values), e.g. speed_control=static")
    a = ap.parse_args()
    import yaml
    overrides = {k: yaml.safe_load(v) for k, v in (x.split("=", 1) for x in a.set)}
    if 1 in a.seeds:
        ap.error("seed 1 is the evaluation seed: choose rho_dev on other seeds")
    rows = {r: [] for r in a.rho}
    for seed in a.seeds:
        sc = mpc_scenario(load_scenario(a.scenario, {**overrides, "seed": seed}), a.kdf)
        models = history_models(sc)
        for r in a.rho:
            sim = FarmSim(mpc_scenario(sc, a.kdf))
            ctrl = InProcessMpc(sim, models, a.kdf, {"rho_dev": r, "rho_dev_reserve": r})   # every unit at r
            m = run_metrics(sim.run(sc.grid["duration_s"], ctrl))
            s = mpc_summary(ctrl.status)
            rows[r].append((m["rotor_speed_distortion_pu_per_s"], m["rotor_speed_distortion_detrended_pu_per_s"],
                            m["nadir_hz"], s["fallbacks"], s["cost_share_mean"]["dev"] if s["cost_share_mean"] else np.nan))
            print(f"seed {seed} rho_dev {r:g}: gamma {rows[r][-1][0]:.4e}", file=sys.stderr, flush=True)
    print(f"\nrho_dev on development seeds {a.seeds} (K_df {a.kdf}, in-process, {Path(a.scenario).name}, "
          f"{overrides or 'the scenario as it is'}; "
          "mean +/- 95 % interval)\n")
    ref = np.array(rows[1.0], float) if 1.0 in rows else None
    print("| rho_dev | gamma (pu/s) | gamma - gamma(rho_dev 1), paired | gamma detrended (pu/s) | nadir (Hz) | rho_dev share of the cost | fallbacks |")
    print("|---|---|---|---|---|---|---|")
    for r, v in rows.items():
        v = np.array(v, float)
        (g, gh), (d, dh), (n, nh) = mean_half_width(v[:, 0]), mean_half_width(v[:, 1]), mean_half_width(v[:, 2])
        pd, ph = mean_half_width(v[:, 0] - ref[:, 0]) if ref is not None else (float("nan"), float("nan"))
        print(f"| {r:g} | {g:.4e} +/- {gh:.1e} | {pd:+.2e} +/- {ph:.1e} | {d:.4e} +/- {dh:.1e} | "
              f"{n:.3f} +/- {nh:.3f} | {np.nanmean(v[:, 4]):.2f} | {int(v[:, 3].sum())} |")


if __name__ == "__main__":
    main()
