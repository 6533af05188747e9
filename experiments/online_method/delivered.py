"""Why the MPC's nadir differs from local droop's on the mixed farm (issue 32), on development
seeds: the QP meets the droop requirement on P_ref (sum of w_i (P_ref,i - P_MPPT,i) equals
local droop's to 1e-12), but a unit's converter and speed controller decide how much of its
P_ref it delivers as P_e, and the requirement is on each unit's own MPPT order, which moves with the speed the QP
leaves its rotor. Per seed, MPC minus droop, averaged from the event to droop's nadir: the farm's
P_e, its MPPT baseline (sum of w_i P_MPPT,i) and the support on it (sum of w_i (P_ref,i -
P_MPPT,i), which differs only as the frequency does), the P_e of the GE groups and of the NREL
group, and the farm's P_e over the 10 s before the nadir.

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

EVENT_S, DT_S = 60.5, 0.1   # the load step after the 60 s warm-up; the control step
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
    print("| seed | nadir MPC - droop [mHz] | droop's nadir [s after the event] | farm P_e [MW] | MPPT baseline [MW] | "
          "support [MW] | GE groups' P_e [MW] | NREL group's P_e [MW] | farm P_e, 10 s before the nadir [MW] |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for seed in a.seeds:
        (ld, _), (lm, _) = run(seed, False), run(seed, True)
        md, mm = run_metrics(ld), run_metrics(lm)
        i0 = int(round(EVENT_S / DT_S))
        i1 = max(int(round(md["nadir_time_s"] / DT_S)), i0 + 10)
        i9 = max(i1 - int(round(10.0 / DT_S)), i0)   # the 10 s before droop's nadir

        def mean_diff(x, start=i0):
            return float(np.mean(np.asarray(x(lm))[start:i1] - np.asarray(x(ld))[start:i1]))

        def weighted(log, field, groups):   # MW: unit_rating_mw is one (aggregated) unit's rating
            return sum(log.unit_rating_mw[g] * log.group_array(g, field).sum(axis=1) for g in groups)

        farm = mean_diff(lambda lg: lg.p_wind_mw)
        base = mean_diff(lambda lg: weighted(lg, "p_mppt_pu", (1, 2, 3)))
        support = mean_diff(lambda lg: weighted(lg, "p_ref_pu", (1, 2, 3)) - weighted(lg, "p_mppt_pu", (1, 2, 3)))
        ge = mean_diff(lambda lg: weighted(lg, "p_e_mean_pu", (1, 2)))
        nrel = mean_diff(lambda lg: weighted(lg, "p_e_mean_pu", (3,)))
        late = mean_diff(lambda lg: lg.p_wind_mw, i9)
        dn = 1e3 * (mm["nadir_hz"] - md["nadir_hz"])
        rows.append((dn, farm, late))
        print(f"| {seed} | {dn:+.1f} | {md['nadir_time_s'] - EVENT_S:.1f} | {farm:+.2f} | {base:+.2f} | {support:+.2f} | "
              f"{ge:+.2f} | {nrel:+.2f} | {late:+.2f} |", flush=True)
    if len(rows) > 2:
        c = np.corrcoef(np.array(rows).T)
        print(f"\ncorrelation over the seeds of the nadir difference with the farm's P_e difference: {c[0, 1]:+.2f} "
              f"(event to nadir), {c[0, 2]:+.2f} (10 s before the nadir)")


if __name__ == "__main__":
    main()
