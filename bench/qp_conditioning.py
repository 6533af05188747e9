"""OSQP iterations of the MPC on the graph's hardest case: 150 turbines sharing their group
models, the paper's load step, 30 s in-process, for each rho_dev given.

    python bench/qp_conditioning.py 1 3 10
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402


def main(rhos):
    sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml",
                                    {"per_turbine": True, "seed": 1, "duration_s": 30.0}), 0.2)
    models = history_models(sc, per_unit=False)
    print("| rho_dev | max iterations | p99 | steps polished | first step above 100 iterations (s) | fallbacks |")
    print("|---|---|---|---|---|---|")
    for rho in rhos:
        sim = FarmSim(sc)
        ctrl = InProcessMpc(sim, models, 0.2, {"time_budget_s": 1.0, "rho_dev": rho})
        sim.run(30.0, ctrl)
        it = np.array([r.iterations for r in ctrl.results])
        first = f"{0.1 * int(np.argmax(it > 100)):.1f}" if (it > 100).any() else "-"
        print(f"| {rho:g} | {it.max()} | {np.percentile(it, 99):.0f} | "
              f"{100 * np.mean([r.polished for r in ctrl.results]):.0f} % | {first} | "
              f"{sum(bool(r.fallback) for r in ctrl.results)} |", flush=True)


if __name__ == "__main__":
    main([float(x) for x in sys.argv[1:]] or [1.0, 3.0, 10.0])
