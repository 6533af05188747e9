"""MPPT, local droop and the MPC over many winds: nadir, gamma (eq. 31 from the event on) and
its detrended form, with paired differences against MPPT, in-process on the paper's scenario
(the paper's plant; --set speed_control=ge: GE's speed controller).

    python experiments/gamma_below_mppt/policy_seeds.py [--seeds 1 2 ... 10] [--kdf 0.2] [--nmpc] [--fit-method multistep]
        [--set NAME=VALUE ...]

--nmpc adds the CasADi/IPOPT peer (bench/nmpc_casadi.py, needs requirements-bench.txt) on the
same winds, with its paired difference against the SDMD MPC. --fit-method multistep adds the
MPC with pre-run models refined by the multi-step fit (sdmd.refine_multistep), paired against
the default models.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.stats import mean_half_width  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402
from wfc_ros.tools.cli import name_values  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402

KEYS = ("nadir_hz", "rotor_speed_distortion_pu_per_s", "rotor_speed_distortion_detrended_pu_per_s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 11)))
    ap.add_argument("--kdf", type=float, default=0.2)
    ap.add_argument("--nmpc", action="store_true", help="add the CasADi/IPOPT peer")
    ap.add_argument("--fit-method", choices=("multistep",), help="add the MPC on models of this fit")
    ap.add_argument("--set", nargs="+", metavar="NAME=VALUE", help="plant parameters, e.g. speed_control=ge")
    a = ap.parse_args()
    plant = name_values(a.set, "--set")
    extra = (("nmpc",) if a.nmpc else ()) + ((f"mpc_{a.fit_method}",) if a.fit_method else ())
    res = {p: [] for p in ("mppt", "droop", "mpc") + extra}
    for seed in a.seeds:
        for pol in ("mppt", "droop"):
            sc = load_scenario(ROOT / "config" / "paper_case.yaml",
                               {**plant, "seed": seed, "control_mode": pol, "kdf_pu_per_hz": a.kdf})
            res[pol].append([run_metrics(FarmSim(sc).run(sc.grid["duration_s"]))[k] for k in KEYS])
        sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml", {**plant, "seed": seed}), a.kdf)
        sim = FarmSim(sc)
        m = run_metrics(sim.run(sc.grid["duration_s"], InProcessMpc(sim, history_models(sc), a.kdf)))
        res["mpc"].append([m[k] for k in KEYS])
        if a.fit_method:
            sim = FarmSim(sc)
            models = history_models(sc, method=a.fit_method)
            m = run_metrics(sim.run(sc.grid["duration_s"], InProcessMpc(sim, models, a.kdf)))
            res[f"mpc_{a.fit_method}"].append([m[k] for k in KEYS])
        if a.nmpc:
            from nmpc_casadi import CasadiNmpc, farm_controller
            sim = FarmSim(sc)
            w = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in sim.plants])
            ctrl, _ = farm_controller(CasadiNmpc(w, sim.plants[0].dfig, 100, sc.dt_s), a.kdf)
            m = run_metrics(sim.run(sc.grid["duration_s"], ctrl))
            res["nmpc"].append([m[k] for k in KEYS])
        print(f"seed {seed} done", file=sys.stderr, flush=True)
    base = np.array(res["mppt"])
    print(f"\nPolicies over seeds {a.seeds} (K_df {a.kdf}, in-process, 10 s, {plant or 'the scenario as it is'}; "
          "mean +/- Student-t 95 % interval; paired differences against MPPT)\n")
    print("| policy | nadir (Hz) | gamma (pu/s) | gamma - MPPT's | gamma detrended (pu/s) | detrended - MPPT's |")
    print("|---|---|---|---|---|---|")
    for pol, rows in res.items():
        r = np.array(rows)
        (n, nh), (g, gh), (d, dh) = (mean_half_width(r[:, i]) for i in range(3))
        (pg, pgh), (pd, pdh) = mean_half_width(r[:, 1] - base[:, 1]), mean_half_width(r[:, 2] - base[:, 2])
        print(f"| {pol} | {n:.3f} +/- {nh:.3f} | {g:.3e} +/- {gh:.1e} | {pg:+.2e} +/- {pgh:.1e} | "
              f"{d:.3e} +/- {dh:.1e} | {pd:+.2e} +/- {pdh:.1e} |")
    if a.nmpc:
        dm, dh = mean_half_width(np.array(res["mpc"])[:, 1] - np.array(res["nmpc"])[:, 1])
        print(f"\nSDMD MPC gamma - peer's, paired: {dm:+.2e} +/- {dh:.1e} pu/s "
              f"({100 * dm / np.mean(np.array(res['nmpc'])[:, 1]):+.1f} % of the peer's)")
    if a.fit_method:
        dm, dh = mean_half_width(np.array(res[f"mpc_{a.fit_method}"])[:, 1] - np.array(res["mpc"])[:, 1])
        print(f"\nMPC on {a.fit_method} models - MPC on the default models, gamma paired: {dm:+.2e} +/- {dh:.1e} pu/s")


if __name__ == "__main__":
    main()
