"""Why the MPC's nadir differs from local droop's on the mixed farm (issue 32), on development
seeds: the QP meets the droop requirement on P_ref (sum of w_i (P_ref,i - P_MPPT,i) equals
local droop's to 1e-12), but a unit's converter and speed controller decide how much of its
P_ref it delivers as P_e. Per seed: the nadir difference, the farm's P_e difference over the
first 5 s after the event, and how the support moved between the makes.

    .venv/bin/python experiments/online_method/delivered.py --seeds 2 3 4 5 6
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc, controller_sections, in_process_values  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario, with_warmup  # noqa: E402

DAMPED = {"gov_t1_s": 59.45, "gov_t2_s": 7.125, "gov_t3_s": 0.5, "duration_s": 120.0}


def run(seed, mpc: bool):
    sc = with_warmup(load_scenario(Path(__file__).resolve().parents[2] / "config" / "mixed_farm.yaml",
                                   {**DAMPED, "seed": seed, "control_mode": "droop"}), 60.0)
    if not mpc:
        return FarmSim(sc).run(sc.grid["duration_s"]), sc
    sc = mpc_scenario(sc, 0.2)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, None, 0.2, *in_process_values(controller_sections(sc, 0.2, "online")))
    return sim.run(sc.grid["duration_s"], ctrl), sc


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[2, 3, 4, 5, 6])
    a = ap.parse_args()
    print("| seed | nadir MPC - droop [mHz] | farm P_e, first 5 s [MW] | support moved to the GE groups [MW] | "
          "their P_e for it [MW] | NREL group's P_e for what it gave up [MW] |")
    print("|---|---|---|---|---|---|")
    for seed in a.seeds:
        (ld, _), (lm, _) = run(seed, False), run(seed, True)
        i0, i1 = int(round(60.5 / 0.1)), int(round(65.5 / 0.1))
        dn = 1e3 * (run_metrics(lm)["nadir_hz"] - run_metrics(ld)["nadir_hz"])
        dpe = float(np.mean(np.array(lm.p_wind_mw[i0:i1]) - np.array(ld.p_wind_mw[i0:i1])))
        moved, pe_ge, pe_nrel = 0.0, 0.0, 0.0
        for g in (1, 2, 3):
            w = lm.unit_rating_mw[g]
            dref = float(np.mean(lm.group_array(g, "p_ref_pu")[i0 + 1:i1 + 1] - ld.group_array(g, "p_ref_pu")[i0 + 1:i1 + 1])) * w
            dpe_g = float(np.mean(lm.group_array(g, "p_e_mean_pu")[i0 + 1:i1 + 1] - ld.group_array(g, "p_e_mean_pu")[i0 + 1:i1 + 1])) * w
            if g in (1, 2):
                moved, pe_ge = moved + dref, pe_ge + dpe_g
            else:
                pe_nrel = dpe_g
        print(f"| {seed} | {dn:+.1f} | {dpe:+.2f} | {moved:+.2f} | {pe_ge:+.2f} | {pe_nrel:+.2f} |", flush=True)


if __name__ == "__main__":
    main()
