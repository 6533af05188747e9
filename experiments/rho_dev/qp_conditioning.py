"""OSQP iterations of the MPC on the graph's hardest case: 150 turbines sharing their group
models, the paper's load step, 30 s in-process, for each rho_dev given (seed 1), or over
several winds, or with other MPC values.

    python experiments/rho_dev/qp_conditioning.py 1 3 10                 # rho_dev values, seed 1
    python experiments/rho_dev/qp_conditioning.py --seeds 1-16           # the default rho_dev, each seed
    python experiments/rho_dev/qp_conditioning.py --set slack_linear=1e5 --set slack_linear=1e6
    python experiments/rho_dev/qp_conditioning.py --seeds 1,19 --set omega_upper_bound=all_units   # eq. 27 as printed
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402


def seed_list(text: str) -> list[int]:
    """'1-16' or '1,3,5'."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def row(label: str, seed: int, values: dict) -> str:
    sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml",   # on GE's speed controller, as measured
                                    {"speed_control": "ge", "per_turbine": True, "seed": seed, "duration_s": 30.0}), 0.2)
    models = history_models(sc, per_unit=False)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, models, 0.2, {"time_budget_s": 1.0, **values})
    sim.run(30.0, ctrl)
    it = np.array([r.iterations for r in ctrl.results])
    solve_ms = 1e3 * np.array([r.solve_s for r in ctrl.results])
    first = f"{0.1 * int(np.argmax(it > 100)):.1f}" if (it > 100).any() else "-"
    return (f"| {label} | {seed} | {it.max()} | {np.percentile(it, 99):.0f} | "
            f"{100 * np.mean([r.polished for r in ctrl.results]):.0f} % | {first} | "
            f"{np.median(solve_ms):.2f} / {np.percentile(solve_ms, 99):.2f} | "
            f"{sum(bool(r.fallback) for r in ctrl.results)} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rho_dev", nargs="*", type=float, help="rho_dev values (seed 1)")
    ap.add_argument("--seeds", type=seed_list, help="winds, e.g. 1-16 (the default MPC values, or each --set)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="an MPC value to try (on --seeds, else seed 1), repeatable")
    a = ap.parse_args(argv)
    print("| values | seed | max iterations | p99 | steps polished | first step above 100 iterations (s) "
          "| solve median / p99 (ms) | fallbacks |")
    print("|---|---|---|---|---|---|---|---|")
    runs = [(f"rho_dev {r:g}", 1, {"rho_dev": r}) for r in a.rho_dev]
    for s in a.set:
        name, _, val = s.partition("=")
        try:
            value = float(val)
        except ValueError:
            value = val
        runs += [(s, seed, {name: value}) for seed in (a.seeds or [1])]
    if not a.set:
        runs += [("defaults", seed, {}) for seed in (a.seeds or [])]
    if not runs:
        runs = [(f"rho_dev {r:g}", 1, {"rho_dev": r}) for r in (1.0, 3.0, 10.0)]
    for label, seed, values in runs:
        print(row(label, seed, values), flush=True)


if __name__ == "__main__":
    main()
