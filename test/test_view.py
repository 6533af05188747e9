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
from wfc_ros.tools.graph import up_exit_code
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
    from wfc_ros.ros.bag import deserialize, read_bag
    return {stamp(x): x for x in (deserialize(m) for m in read_bag(bag_dir).messages if m.topic == topic)}


def view_channels(path) -> dict:
    """{topic: [payload]} of a view_channels.mcap (JSON messages), in log-time order."""
    from mcap.reader import make_reader
    out = {}
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            out.setdefault(channel.topic, []).append(json.loads(message.data))
    return out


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
    assert up_exit_code(up.returncode, out) == 0, err[-3000:]     # a hung DDS teardown after the summary is no failure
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
    # the recording's view channels (written by wfc up beside the bag) hold what the client saw
    rec = {r["t_s"]: r for r in view_channels(out / "bag" / "view_channels.mcap")["/view/farm_response"]}
    assert s["view_channels"]["/view/farm_response"] == len(rec) == s["grid_samples_seen"]
    for r in response[1:]:
        assert {k: rec[r["t_s"]][k] for k in ("frequency_hz", "required_mw", "groups")} == \
            {k: r[k] for k in ("frequency_hz", "required_mw", "groups")}


def test_the_derived_channels_law_on_a_known_input():
    from wfc_ros.core.view import farm_response, group_power_mw, rotor_speed
    w, support = group_power_mw(75.0, [0.62, 0.60], [0.60, 0.60])       # two units of 75 MW
    assert w == 150.0 and support == pytest.approx(1.5)
    r = farm_response(12.5, 49.9, -0.1, 0.2, {1: (w, support), 2: (75.0, 0.5)})
    assert r["required_mw"] == pytest.approx(0.2 * 0.1 * 225.0) and r["delivered_mw"] == pytest.approx(2.0)
    s = rotor_speed(1.0, [0.8, 1.0, 1.2], 0.7, 1.3)
    assert (s["omega_lowest_pu"], s["omega_highest_pu"], s["omega_mean_pu"]) == (0.8, 1.2, pytest.approx(1.0))


def test_the_view_derives_from_the_messages_it_is_fed_and_only_for_wanted_channels():
    from types import SimpleNamespace as N
    from wfc_ros.core.view import FarmView

    def msg(t_ns, **fields):
        return N(header=N(stamp=N(sec=t_ns // 10**9, nanosec=t_ns % 10**9)), **fields)

    def state(t_ns, p_e):
        return msg(t_ns, rated_power_mw=75.0, p_e_pu=p_e, p_mppt_pu=[0.5] * len(p_e), omega_r_pu=[1.0, 1.1][:len(p_e)],
                   omega_min_pu=0.7, omega_max_pu=1.3)
    farm = FarmView(0.2)
    assert farm.derive("/farm/group_1/state", state(10**8, [0.6, 0.7]), lambda ch: False) == []
    assert not farm.uses("/farm/group_1/p_ref") and not farm.uses("/mpc/status")
    out = farm.derive("/farm/group_1/state", state(10**8, [0.6, 0.7]))
    assert [(c, t) for c, _, t in out] == [("/view/group_1/rotor_speed", 10**8)]
    assert out[0][1]["omega_highest_pu"] == 1.1
    farm.derive("/farm/group_2/state", state(10**8, [0.5]), lambda ch: ch == "/view/farm_response")
    ((ch, r, t),) = farm.derive("/grid/state", msg(1_100_000_000, frequency_hz=49.9, delta_f_hz=-0.1))
    assert (ch, t, r["groups"]) == ("/view/farm_response", 1_100_000_000, 2) and r["t_s"] == pytest.approx(1.1)
    assert r["required_mw"] == pytest.approx(0.2 * 0.1 * 225.0) and r["delivered_mw"] == pytest.approx(75.0 * 0.3)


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


@pytest.mark.parametrize("host, warned", [("0.0.0.0", True), ("127.0.0.1", False)])
def test_a_view_bound_beyond_this_host_says_it_has_no_authentication(capfd, host, warned):
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from wfc_ros.ros.view_node import ViewNode
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = ViewNode(context=ctx, parameter_overrides=[Parameter("host", value=host), Parameter("port", value=0)])
        assert node.port > 0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    err = capfd.readouterr().err
    assert f"serving 9 topics on ws://{host}:" in err     # the 3 default groups: 2 topics each, and 3 others
    assert (f"the view binds {host}: its WebSocket server has no authentication" in err) is warned, err


def test_the_shipped_layout_names_only_served_topics():
    from wfc_ros.ros.view_node import served_topics
    served = {t for t, _, _ in served_topics([1, 2, 3])} | {"/view/farm_response"} | \
        {f"/view/group_{g}/rotor_speed" for g in (1, 2, 3)}
    assert layout_topics() and layout_topics() <= served, sorted(layout_topics() - served)


@pytest.mark.parametrize("name", ["mppt_kdf0.2", "droop_kdf0.2", "mpc_kdf0.2"])
def test_each_shipped_bag_opens_in_the_layout_with_its_view_channels(tmp_path, name):
    """bags/*/view_channels.mcap is what `wfc bag view-channels` writes from the bag now, and with
    the bag it carries every topic the shipped layout names."""
    from wfc_ros.ros.bag import deserialize, read_bag
    from wfc_ros.tools.bag_tools import write_view_channels
    bag_dir = ROOT / "bags" / name
    b = read_bag(bag_dir)
    res = write_view_channels(b, 0.2, tmp_path / "v.mcap")
    shipped, now = view_channels(bag_dir / "view_channels.mcap"), view_channels(tmp_path / "v.mcap")
    assert shipped == now and {t: len(v) for t, v in now.items()} == res["channels"] and res["messages_not_decoded"] == 0
    # a local policy's run has no central command: only its P_ref and MPC panels stay empty
    central = {"/mpc/status"} | {f"/farm/group_{g}/p_ref" for g in (1, 2, 3)}
    assert layout_topics() <= set(b.topics()) | set(now) | (central if name != "mpc_kdf0.2" else set())
    assert len(now["/view/farm_response"]) == b.topics()["/grid/state"]["count"]
    # the requirement is -K_df delta_f W of the farm's 3 groups of 50 GE 1.5 MW turbines
    firsts = [deserialize(next(m for m in b.messages if m.topic == f"/farm/group_{g}/state")) for g in (1, 2, 3)]
    rated = sum(float(m.rated_power_mw) * len(m.p_e_pu) for m in firsts)     # a unit's rating, per unit
    assert rated == 225.0
    assert all(r["required_mw"] == pytest.approx(-0.2 * r["delta_f_hz"] * rated) for r in now["/view/farm_response"][3:])
    assert now["/view/farm_response"][-1]["nadir_hz"] == min(r["frequency_hz"] for r in now["/view/farm_response"])


def test_a_state_that_does_not_decode_is_skipped_and_counted(tmp_path):
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.tools.bag_tools import write_view_channels
    b = read_bag(ROOT / "bags" / "mpc_kdf0.2")
    whole = write_view_channels(b, out=tmp_path / "a.mcap")
    k = next(i for i, m in enumerate(b.messages) if m.topic == "/farm/group_2/state")
    b.messages[k].data = b"\x00\x01\x00\x00garbage"
    res = write_view_channels(b, out=tmp_path / "b.mcap")
    assert res["messages_not_decoded"] == 1
    assert res["channels"]["/view/group_2/rotor_speed"] == whole["channels"]["/view/group_2/rotor_speed"] - 1
    assert res["channels"]["/view/farm_response"] == whole["channels"]["/view/farm_response"]


def test_view_channels_of_a_bag_without_its_k_df_or_a_bad_one_are_refused(tmp_path, capsys):
    from wfc_ros.tools.cli import main
    for extra, expect in (([], "no /mpc/status to take K_df from: give it (--kdf)"),
                          (["--kdf", "-0.1"], "--kdf -0.1: K_df is at least 0")):
        assert main(["bag", "view-channels", str(ROOT / "bags" / "droop_kdf0.2"), "--out", str(tmp_path / "v.mcap"),
                     *extra]) == 2
        assert expect in capsys.readouterr().err
    assert not (tmp_path / "v.mcap").exists()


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
    # recorded before TurbineGroupState had inertia_s: read with the appended field as 0
    # (msg_schemas/README.md), the group's rotor speeds are those of the recorded states
    bag = recorded(bag_dir, "/farm/group_2/state")
    assert len(speeds) >= 50
    for r in speeds:
        m = bag[(int(r["t_s"]), round((r["t_s"] - int(r["t_s"])) * 1e9))]
        assert r["omega_lowest_pu"] == min(m.omega_r_pu) and r["omega_highest_pu"] == max(m.omega_r_pu)
        assert (r["omega_min_pu"], r["omega_max_pu"]) == (m.omega_min_pu, m.omega_max_pu)


def test_niceness_reaches_every_thread_of_the_process_and_never_lowers_it():
    code = ("import os, threading, time\n"
            "from wfc_ros.ros.node_util import set_niceness\n"
            "t = threading.Thread(target=time.sleep, args=(2,), daemon=True); t.start()\n"
            "base = os.getpriority(os.PRIO_PROCESS, 0)\n"
            "a = set_niceness(7); b = set_niceness(3)\n"
            "print(max(base, 7), a, b, sorted({os.getpriority(os.PRIO_PROCESS, int(x)) for x in os.listdir('/proc/self/task')}))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    want, a, b, threads = r.stdout.split(None, 3)
    assert a == b == want and threads == f"[{want}]\n"    # 3 < 7: the second call lowers nothing
