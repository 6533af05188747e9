"""A SCADA gateway that is not ROS: a plain DDS participant (Eclipse Cyclone DDS's Python
binding) that speaks the graph's topics by their ROS 2 DDS names (rt/<topic>,
<pkg>::msg::dds_::<Type>_), as an integrator would from msg_schemas/README.md.

It plays the grid's part: for each step k it publishes a frequency sample on rt/grid/state
and waits for every group's P_ref for step k on rt/farm/group_<id>/p_ref. Options inject
what a real gateway may do: repeat a sample, send an old one, or go silent for a while.

    python dds_gateway.py DOMAIN OUT.json --steps 30 --step-at 10 --delta-f -0.2 \
        [--duplicate-at K] [--old-at K] [--silent-at K --silent-s S]
"""
import argparse
import json
import sys
import time
from pathlib import Path

# The exchanged types (IDL) and the localhost-only discovery come from the example gateway of
# the whole plant (docs/examples/plant_gateway.py), which an integrator starts from.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "examples"))
from plant_gateway import GridState_, Header_, PowerCommand_, Time_, matched  # noqa: E402

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402


def sample(k: int, df: float, dt_s: float = 0.1) -> GridState_:
    ns = int(round(k * dt_s * 1e9))
    return GridState_(Header_(Time_(ns // 10**9, ns % 10**9), ""), 50.0 + df, 50.0, df, 0.0, 0.0, 0.0, 0.0, k, [])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("domain", type=int)
    ap.add_argument("out")
    ap.add_argument("--groups", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--step-at", type=int, default=10)
    ap.add_argument("--delta-f", type=float, default=-0.2)
    ap.add_argument("--duplicate-at", type=int)
    ap.add_argument("--old-at", type=int)
    ap.add_argument("--silent-at", type=int)
    ap.add_argument("--silent-s", type=float, default=0.0)
    ap.add_argument("--period-s", type=float, default=0.1, help="one sample per period of wall time, as a SCADA sends")
    ap.add_argument("--readers", type=int, default=4, help="matched readers of rt/grid/state to wait for")
    a = ap.parse_args()

    dp = DomainParticipant(a.domain)
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    grid = DataWriter(dp, Topic(dp, "rt/grid/state", GridState_), qos=Qos(reliable, Policy.History.KeepLast(1000)))
    readers = {g: DataReader(dp, Topic(dp, f"rt/farm/group_{g}/p_ref", PowerCommand_),
                             qos=Qos(reliable, Policy.History.KeepLast(1))) for g in a.groups}
    end = time.monotonic() + 120
    while matched(grid) < a.readers and time.monotonic() < end:
        time.sleep(0.05)
    print(f"matched readers of rt/grid/state: {matched(grid)}", flush=True)
    time.sleep(0.5)
    log = {"sent": [], "p_ref": {}, "timeouts": []}
    t_next = time.monotonic()
    for k in range(a.steps):
        t_next += a.period_s
        if a.silent_at is not None and k == a.silent_at:
            time.sleep(a.silent_s)
            t_next = time.monotonic() + a.period_s
        df = a.delta_f if k >= a.step_at else 0.0
        grid.write(sample(k, df))
        log["sent"].append([k, df])
        if a.duplicate_at is not None and k == a.duplicate_at:
            grid.write(sample(k, df))             # the same sample again
            log["sent"].append([k, df])
        if a.old_at is not None and k == a.old_at:
            grid.write(sample(k - 2, 0.5))        # an old sample, arriving late
            log["sent"].append([k - 2, 0.5])
        got = {}
        t_end = time.monotonic() + 2.0
        while len(got) < len(a.groups) and time.monotonic() < t_end:
            for g, rd in readers.items():
                for c in rd.take(N=10):
                    kk = round((c.header.stamp.sec * 10**9 + c.header.stamp.nanosec) / 1e8)
                    log["p_ref"].setdefault(str(kk), {})[str(g)] = list(c.p_ref_pu)
                    if kk == k:
                        got[g] = True
            time.sleep(0.002)
        if len(got) < len(a.groups):
            log["timeouts"].append(k)
        time.sleep(max(0.0, t_next - time.monotonic()))
        print(f"step {k}: delta_f {df:+.3f} Hz, P_ref from groups {sorted(got)}", flush=True)
    with open(a.out, "w") as fh:
        json.dump(log, fh)


if __name__ == "__main__":
    main()
