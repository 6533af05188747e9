"""A campaign on a Dask LocalCluster (`--scheduler local:2`) against the same campaign on the
process pool (`--jobs 2`, the peer), in one process: wall time of each, and whether their
campaign.json agree but for the timing fields, against a second `--jobs 2` campaign (goal:
identical, wall time within 10 %).

    python bench/bench_scheduler.py [--spec config/campaigns/sustained.yaml] [--seeds 4] [--repeats 2]

The runs' pre-run models are fitted once before (the model cache), so both time the runs; the
Dask wall time includes starting and stopping its cluster, as a user's command does (measured
alone too, as a fixed cost). The two alternate, so that a drift of the machine's load falls on
both.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wfc_ros.tools.campaign import load_spec, run_campaign, without_timing  # noqa: E402
from wfc_ros.tools.executors import dask_client  # noqa: E402


def cluster_start_stop_s() -> float:
    """Starting a LocalCluster of two workers, connecting and closing it: Dask's fixed cost."""
    t0 = time.perf_counter()
    client, cluster = dask_client("local:2")
    client.wait_for_workers(2)
    client.close()
    cluster.close()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "config" / "campaigns" / "sustained.yaml"))
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    spec = load_spec(a.spec)
    seeds = list(range(1, a.seeds + 1))
    quiet = lambda msg: None  # noqa: E731
    with tempfile.TemporaryDirectory() as d:
        os.environ.setdefault("WFC_MODEL_CACHE", str(Path(d) / "models"))
        run_campaign(spec, seeds, Path(d) / "warm", jobs=2, progress=quiet)   # fills the model cache
        walls = {"jobs 2": [], "local:2": []}
        results = {"jobs 2": [], "local:2": []}
        for r in range(a.repeats):
            order = (("jobs 2", None), ("local:2", "local:2"))
            for name, scheduler in (order if r % 2 == 0 else order[::-1]):
                t0 = time.perf_counter()
                res = run_campaign(spec, seeds, Path(d) / f"{r}_{name}", jobs=2, scheduler=scheduler,
                                   progress=quiet)
                walls[name].append(time.perf_counter() - t0)
                results[name].append(res)
                print(f"repeat {r + 1}: {name} {walls[name][-1]:.1f} s", file=sys.stderr, flush=True)
        fixed = [cluster_start_stop_s() for _ in range(3)]
    med = {k: float(np.median(v)) for k, v in walls.items()}
    runs = len(results["jobs 2"][0]["runs"])
    print(f"\n{Path(a.spec).name}: {a.seeds} seeds, {runs} runs per campaign, {a.repeats} repeats, 2 cores\n")
    print("| path | median wall (s) | p99 wall (s) | ratio to --jobs 2 (median) | goal |")
    print("|---|---|---|---|---|")
    for k, v in walls.items():
        goal = "within 10 %" if k != "jobs 2" else "-"
        print(f"| `{'--jobs 2' if k == 'jobs 2' else '--scheduler ' + k}` | {med[k]:.1f} | "
              f"{np.percentile(v, 99):.1f} | {med[k] / med['jobs 2']:.3f} | {goal} |")
    print(f"| LocalCluster of 2 started and stopped, alone | {np.median(fixed):.1f} | {np.percentile(fixed, 99):.1f} "
          "| - | a fixed cost per campaign |")
    ref = results["jobs 2"][0]
    print("\nAgainst the first `--jobs 2` campaign, campaign.json but for the timing fields:\n")
    print("| path | campaigns equal | runs that differ | of them, with other fallback counts |")
    print("|---|---|---|---|")
    for k, rs in results.items():
        others = rs[1:] if k == "jobs 2" else rs
        diff = [differing_runs(ref, x) for x in others]
        print(f"| `{'--jobs 2' if k == 'jobs 2' else '--scheduler ' + k}` | "
              f"{sum(1 for x in others if without_timing(x) == without_timing(ref))} of {len(others)} | "
              f"{sum(len(x) for x in diff)} | {sum(sum(1 for f in x if f) for x in diff)} |")
    print("\nA run's fallback on time_budget_s is decided by wall time: where the runs of two campaigns"
          "\ndiffer, two --jobs campaigns differ the same way.")


def differing_runs(a: dict, b: dict) -> list:
    """For each run that differs (timing aside): whether its MPC fallback counts differ."""
    import json
    ra, rb = (json.loads(without_timing(x))["runs"] for x in (a, b))
    return [x.get("fallbacks") != y.get("fallbacks") for x, y in zip(ra, rb) if x != y]

if __name__ == "__main__":
    main()
