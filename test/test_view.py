"""The live view (issue 35): `wfc up --view PORT` serves the graph's topics to a Foxglove client
over the Foxglove WebSocket protocol; what a client decodes equals the bag of the same run."""
import json
import socket
import subprocess
from contextlib import contextmanager
import sys

import pytest
import yaml

from conftest import PAPER_CASE, ROOT
from wfc_ros.tools.view_client import FoxgloveClient

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def wfc_process(*args):
    """`wfc ARGS` as a child, killed on the way out if it is still running."""
    proc = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def stamp(m) -> tuple:
    return m.header.stamp.sec, m.header.stamp.nanosec


def recorded(bag_dir, topic: str) -> dict:
    """The bag's messages of ``topic``, decoded, by header stamp."""
    from rclpy.serialization import deserialize_message
    from wfc_ros.ros.bag import message_class, read_bag
    return {stamp(x): x for x in (deserialize_message(m.data, message_class(m.type))
                                  for m in read_bag(bag_dir).messages if m.topic == topic)}


@pytest.mark.graph
@pytest.mark.realtime
def test_a_client_sees_the_running_graph_as_the_bag_records_it(tmp_path):
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    doc = yaml.safe_load(PAPER_CASE.read_text())
    doc["grid"]["ros__parameters"].update(duration_s=6.0, real_time=True)
    sc = tmp_path / "sc.yaml"
    sc.write_text(yaml.safe_dump(doc))
    port, out = free_port(), tmp_path / "run"
    with wfc_process("up", sc, "--view", port, "--out", out) as up:
        c = FoxgloveClient(port)
        c.pump(1.0)
        assert c.info is not None and c.info["op"] == "serverInfo"
        wanted = {"/grid/state", "/farm/group_1/state", "/farm/group_1/p_ref", "/farm/group_3/p_ref",
                  "/mpc/status", "/diagnostics", "/view/farm_response", "/view/group_1/rotor_speed"}
        assert wanted <= set(c.channels), sorted(c.channels)
        assert layout_topics() <= set(c.channels)      # the shipped layout finds every topic it names
        assert c.channels["/grid/state"]["schemaEncoding"] == "ros2msg"
        c.subscribe("/grid/state", "/farm/group_1/p_ref", "/view/farm_response")
        c.pump(60.0, until=lambda: len(c.messages.get("/grid/state", [])) >= 5)    # the graph is stepping
        c.close()                                  # a client that leaves and comes back mid-run
        c = FoxgloveClient(port)
        c.pump(0.5)
        c.subscribe("/grid/state", "/farm/group_1/p_ref", "/view/farm_response")
        c.pump(30.0, until=lambda: len(c.messages.get("/grid/state", [])) >= 15)
        grid, p_ref = c.decode("/grid/state"), c.decode("/farm/group_1/p_ref")
        response = c.decode("/view/farm_response")
        c.close()
        _, err = up.communicate(timeout=120)
    assert up.returncode == 0, err[-3000:]
    assert len(grid) >= 5 and len(p_ref) >= 5 and len(response) >= 5
    bag = recorded(out / "bag", "/grid/state")
    for m in grid:
        r = bag[stamp(m)]
        assert (m.frequency_hz, m.delta_f_hz, m.step) == (r.frequency_hz, r.delta_f_hz, r.step)
    bag = recorded(out / "bag", "/farm/group_1/p_ref")
    assert all(list(m.p_ref_pu) == list(bag[stamp(m)].p_ref_pu) for m in p_ref)
    # the paper case: 3 groups of 50 GE 1.5 MW turbines, K_df 0.2 pu/Hz
    assert all(r["groups"] == 3 for r in response[1:])
    assert all(r["required_mw"] == pytest.approx(-0.2 * r["delta_f_hz"] * 225.0) for r in response[1:])
    s = json.loads((out / "up_summary.json").read_text())
    assert s["mpc_fallbacks_seen"] == 0                # the clients did not disturb the loop


def test_the_derived_channels_law_on_a_known_input():
    from wfc_ros.core.view import farm_response, group_power_mw, rotor_speed
    w, support = group_power_mw(75.0, [0.62, 0.60], [0.60, 0.60])       # two units of 75 MW
    assert w == 150.0 and support == pytest.approx(1.5)
    r = farm_response(12.5, 49.9, -0.1, 0.2, {1: (w, support), 2: (75.0, 0.5)})
    assert r["required_mw"] == pytest.approx(0.2 * 0.1 * 225.0) and r["delivered_mw"] == pytest.approx(2.0)
    s = rotor_speed(1.0, [0.8, 1.0, 1.2], 0.7, 1.3)
    assert (s["omega_lowest_pu"], s["omega_highest_pu"], s["omega_mean_pu"]) == (0.8, 1.2, pytest.approx(1.0))


def layout_topics() -> set:
    """Every topic the shipped layout's panels name (a message path's topic part)."""
    layout = json.loads((ROOT / "docs" / "foxglove" / "wfc_layout.json").read_text())
    named = set()

    def walk(x):
        if isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        elif isinstance(x, str) and x.startswith("/"):
            named.add(x.split(".")[0])
    walk(layout["configById"])
    return named


def test_the_shipped_layout_names_only_served_topics():
    from wfc_ros.ros.view_node import served_topics
    served = {t for t, _, _ in served_topics([1, 2, 3])} | {"/view/farm_response"} | \
        {f"/view/group_{g}/rotor_speed" for g in (1, 2, 3)}
    assert layout_topics() and layout_topics() <= served, sorted(layout_topics() - served)


@pytest.mark.graph
@pytest.mark.realtime
def test_a_replayed_bag_goes_to_the_same_view(tmp_path):
    """`wfc replay BAG --view PORT`: the bag's topics through the same server, as recorded."""
    pytest.importorskip("foxglove")
    pytest.importorskip("websockets")
    bag_dir = ROOT / "bags" / "mpc_kdf0.2"
    port = free_port()
    with wfc_process("replay", bag_dir, "--view", port, "--rate", 2, "--wait-for-subscribers", 3) as rp:
        c = FoxgloveClient(port)
        c.pump(0.5)
        assert layout_topics() <= set(c.channels)
        c.subscribe("/grid/state", "/farm/group_2/p_ref", "/view/group_2/rotor_speed")
        c.pump(8.0)
        grid, p_ref = c.decode("/grid/state"), c.decode("/farm/group_2/p_ref")
        speeds = c.decode("/view/group_2/rotor_speed")
        c.close()
        _, err = rp.communicate(timeout=60)
    assert rp.returncode == 0, err[-3000:]
    bag = recorded(bag_dir, "/grid/state")
    assert len(grid) >= 50 and all(m.frequency_hz == bag[stamp(m)].frequency_hz for m in grid)
    bag = recorded(bag_dir, "/farm/group_2/p_ref")
    assert len(p_ref) >= 50 and all(list(m.p_ref_pu) == list(bag[stamp(m)].p_ref_pu) for m in p_ref)
    # these bags were recorded before TurbineGroupState had inertia_s: the view forwards their
    # bytes but cannot decode them for the derived channel, and goes on serving the rest
    assert speeds == []
