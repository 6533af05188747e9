"""Recording (issue 5): every bag the product writes, read back by two independent readers."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from wfc_ros.ros.bag import BagError, BagWriter, deserialize, read_bag


def run_cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    r = run_cli("run", "--policy", "droop", "--duration", "2", "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    with open(out / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return out, rows


@pytest.mark.graph
def test_bag_layout_and_metadata(recorded):
    out, _ = recorded
    import yaml
    meta = yaml.safe_load((out / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    names = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {"/grid/state", "/clock", "/farm/group_1/state"} <= set(names)
    assert names["/grid/state"]["message_count"] == 21  # steps 0..20, none lost
    assert meta["message_count"] == sum(t["message_count"] for t in names.values())
    # nothing counted as lost either (/diagnostics has many publishers: their sequence
    # numbers interleave and are no gap)
    assert meta["custom_data"]["messages_lost"] == "0"


@pytest.mark.graph
def test_rosbags_reads_what_was_published(recorded):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    out, rows = recorded
    ts = get_typestore(Stores.ROS2_JAZZY)
    grid, omega = {}, {}
    with Reader(out / "bag") as r:
        types = {}
        for c in r.connections:  # the custom types come from the bag's own schemas
            if c.msgtype.startswith("msg_schemas/"):
                types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        ts.register(types)
        for c, _, raw in r.messages():
            m = ts.deserialize_cdr(raw, c.msgtype)
            if c.topic == "/grid/state":
                grid[int(m.step)] = m.frequency_hz
            elif c.topic == "/farm/group_2/state":
                omega[round(m.header.stamp.sec * 10 + m.header.stamp.nanosec * 1e-8)] = float(m.omega_r_pu[0])
    for k, row in enumerate(rows):
        assert grid[k] == pytest.approx(float(row["frequency_hz"]), rel=1e-8)  # the CSV keeps 9 digits
        assert omega[k] == pytest.approx(float(row["g2_omega_r_pu"]), rel=1e-8)


@pytest.mark.graph
def test_mcap_ros2_reads_what_was_published(recorded):
    from mcap_ros2.reader import read_ros2_messages
    out, rows = recorded
    mcap = next((out / "bag").glob("*.mcap"))
    grid = {int(m.ros_msg.step): m.ros_msg.frequency_hz for m in read_ros2_messages(str(mcap))
            if m.channel.topic == "/grid/state"}
    assert sorted(grid) == list(range(len(rows)))
    for k, row in enumerate(rows):
        assert grid[k] == pytest.approx(float(row["frequency_hz"]), rel=1e-8)  # the CSV keeps 9 digits


@pytest.mark.graph
def test_offline_tools_agree_with_the_run(recorded, tmp_path):
    out, rows = recorded
    r = run_cli("bag", "metrics", out / "bag")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    ref = json.loads((out / "metrics.json").read_text())
    assert m["nadir_hz"] == pytest.approx(ref["nadir_hz"], abs=1e-12)
    assert m["rotor_speed_distortion_pu_per_s"] == pytest.approx(ref["rotor_speed_distortion_pu_per_s"], rel=1e-9)
    info = json.loads(run_cli("bag", "info", out / "bag").stdout)
    assert info["topics"]["/grid/state"] == {"type": "msg_schemas/msg/GridState", "count": 21}
    assert info["size_bytes"] > 0 and info["duration_s"] > 0
    r = run_cli("bag", "export", out / "bag", "--out", tmp_path / "csv")
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "csv" / "grid__state.csv", newline="") as fh:
        exported = list(csv.DictReader(fh))
    assert [float(x["frequency_hz"]) for x in exported] == pytest.approx([float(x["frequency_hz"]) for x in rows])
    r = run_cli("bag", "plot", out / "bag", "--out", tmp_path / "png")
    assert r.returncode == 0 and (tmp_path / "png" / "frequency_hz.png").stat().st_size > 5000


@pytest.mark.graph
@pytest.mark.realtime
def test_recorder_killed_with_sigkill_leaves_a_readable_bag(tmp_path, paper_case):
    from sim_nodes.scenario import scenario_sections
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.graph import NODE_MODULES, Children, node_command
    from wfc_ros.ros.params_file import write_params_file
    sc = load_scenario(paper_case, {"control_mode": "droop", "duration_s": 0.0})
    sec = scenario_sections(sc)
    sec["grid"].update({"real_time": True, "min_subscribers": 4})  # 3 groups + the recorder
    for g in (1, 2, 3):
        sec[f"turbine_group_{g}"]["min_subscribers"] = 2
    sec["recorder"] = {"bag_path": str(tmp_path / "bag"), "flush_period_s": 1.0}
    pf = tmp_path / "p.yaml"
    write_params_file(pf, sec)
    with Children(tmp_path / "logs") as ch:
        rec = ch.start("recorder", node_command(NODE_MODULES["recorder"], pf, "recorder"))
        for g in (1, 2, 3):
            ch.start(f"g{g}", node_command(NODE_MODULES["turbine_group"], pf, f"turbine_group_{g}"))
        ch.start("grid", node_command(NODE_MODULES["grid"], pf, "grid"))
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the recorder has flushed some grid samples
            time.sleep(0.2)
            try:
                if any(m.topic == "/grid/state" for m in read_bag(tmp_path / "bag").messages):
                    break
            except BagError:
                pass
        # the recorder's flushes as they happen (each rewrites metadata.yaml), for 2.5 s
        flushes, end = [], time.monotonic() + 2.5
        while time.monotonic() < end:
            t = (tmp_path / "bag" / "metadata.yaml").stat().st_mtime_ns
            if not flushes or t != flushes[-1]:
                flushes.append(t)
            time.sleep(0.02)
        t_kill = time.time_ns()
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait()
    # by design a flush comes within flush_period_s (1 s) and the 0.2 s period of its check; a
    # recorder that flushed later did not keep real time, and the loss bound cannot be judged
    design_s = 1.0 + 0.2
    gaps_s = np.diff(flushes + [t_kill]) * 1e-9
    assert gaps_s.max() <= design_s + 0.1, (
        f"the recorder's flushes came up to {gaps_s.max():.2f} s apart (design {design_s} s): it did not "
        "keep real time on this machine, so what SIGKILL loses is not what its flush period bounds")
    b = read_bag(tmp_path / "bag")
    steps = [m for m in b.messages if m.topic == "/grid/state"]
    assert len(steps) >= 5
    lost_s = (t_kill - max(m.log_time_ns for m in steps)) * 1e-9
    # what was received before the last flush is in the file: the loss is the time since it and a step
    assert lost_s <= gaps_s[-1] + 0.1 + 0.05, f"{lost_s:.2f} s lost, {gaps_s[-1]:.2f} s after the last flush"
    assert any("truncated" in p for p in b.problems)  # no footer: reported, and the rest is read
    # the recovered records decode with mcap-ros2-support's decoder and the bag's own schema
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    enc, text = b.schemas["msg_schemas/msg/GridState"]
    dec = DecoderFactory().decoder_for("cdr", Schema(id=1, name="msg_schemas/msg/GridState", encoding=enc,
                                                     data=text.encode()))
    decoded = [dec(m.data).step for m in steps]
    assert decoded == list(range(decoded[0], decoded[0] + len(decoded)))  # consecutive, nothing lost inside


def raw_mcap(d, topic, schema, data):
    """A one-message bag directory (no metadata.yaml) written with the plain mcap Writer;
    schema: (name, ros2msg text) or None for a channel without schema."""
    from mcap.writer import Writer
    d.mkdir()
    with open(d / f"{d.name}.mcap", "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(name=schema[0], encoding="ros2msg", data=schema[1]) if schema else 0
        c = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
        w.add_message(channel_id=c, log_time=1, data=data, publish_time=1)
        w.finish()
    return d


def make_bag(path, n=50):
    w = BagWriter(path)
    w.add_topic("/x", "builtin_interfaces/msg/Time")
    for k in range(n):
        w.write("/x", 1_000_000_000 + k * 100_000_000, bytes([0, 1, 0, 0]) + int(k).to_bytes(4, "little") + bytes(4))
        if k % 10 == 9:
            w.flush()
    w.close()
    return path


def test_bad_bags_give_clear_messages_and_keep_what_is_readable(tmp_path):
    good = make_bag(tmp_path / "good")
    b = read_bag(good)
    assert len(b.messages) == 50 and b.problems == []
    f = next(good.glob("*.mcap"))
    data = f.read_bytes()
    # truncated in the middle of the data: the complete chunks before the cut are read
    cut = make_bag(tmp_path / "cut")
    (next(cut.glob("*.mcap"))).write_bytes(data[: len(data) // 2])
    b = read_bag(cut)
    assert 0 < len(b.messages) < 50 and any("truncated or corrupt" in p and "cut_0.mcap" in p for p in b.problems)
    # corrupt bytes
    bad = make_bag(tmp_path / "bad")
    blob = bytearray(data)
    blob[len(blob) // 4: len(blob) // 2] = b"\xff" * (len(blob) // 2 - len(blob) // 4)
    (next(bad.glob("*.mcap"))).write_bytes(bytes(blob))
    b = read_bag(bad)
    assert len(b.messages) < 50 and b.problems
    # missing metadata.yaml: read anyway, and said
    nometa = make_bag(tmp_path / "nometa")
    (nometa / "metadata.yaml").unlink()
    b = read_bag(nometa)
    assert len(b.messages) == 50 and any("no metadata.yaml" in p for p in b.problems)
    # empty bag (no messages) and an empty directory
    e = BagWriter(tmp_path / "empty")
    e.close()
    assert any("holds no messages" in p for p in read_bag(tmp_path / "empty").problems)
    (tmp_path / "nothing").mkdir()
    with pytest.raises(BagError, match="nothing: no .mcap file"):
        read_bag(tmp_path / "nothing")
    r = run_cli("bag", "info", tmp_path / "missing")
    assert r.returncode == 2 and "missing: no such bag" in r.stderr


def test_bag_without_schemas_is_reported(tmp_path):
    d = raw_mcap(tmp_path / "raw", "/y", None, b"\x00\x01\x00\x00")
    b = read_bag(d)
    assert len(b.messages) == 1 and any("no schema" in p or "no metadata.yaml" in p for p in b.problems)


@pytest.mark.graph
def test_identify_from_a_recorded_bag(recorded, tmp_path):
    out, rows = recorded
    r = run_cli("identify", out / "bag", "--group", "2", "--alpha", "0.02", "--out", tmp_path / "m.json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    # every recorded step is used once; re-announced initial states are rejected as repeated stamps
    from wfc_ros.ros.bag import deserialize
    msgs = [deserialize(m) for m in read_bag(out / "bag").messages if m.topic == "/farm/group_2/state"]
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs]
    assert rep["n_samples"] + rep["segments"] == len(set(stamps)) >= len(rows)
    assert rep["rejected_stamp"] == len(stamps) - len(set(stamps))
    assert rep["rejected_nonfinite"] == rep["rejected_range"] == rep["rejected_wind"] == 0
    r = run_cli("identify", out / "bag", "--group", "9", "--alpha", "0.02", "--out", tmp_path / "m9.json")
    assert r.returncode == 2 and "no messages on /farm/group_9/state" in r.stderr


@pytest.mark.parametrize("name, nadir, gamma, at_end", [("mppt_kdf0.2", 49.276, 2.302e-3, False),
                                                        ("droop_kdf0.2", 49.730, 3.729e-3, True),
                                                        ("mpc_kdf0.2", 49.728, 3.500e-3, True)])
def test_reference_bags(name, nadir, gamma, at_end):
    """The committed bags (the paper's plant) open with both readers and hold the results
    bags/README.md lists."""
    from pathlib import Path
    from mcap_ros2.reader import read_ros2_messages
    from wfc_ros.tools import bag_tools
    bag = Path(__file__).resolve().parent.parent / "bags" / name
    b = read_bag(bag)
    assert b.problems == []
    m = bag_tools.metrics(b)
    assert round(m["nadir_hz"], 3) == nadir and float(f"{m['rotor_speed_distortion_pu_per_s']:.3e}") == gamma
    assert m["nadir_at_end"] is at_end                              # droop's and the MPC's: the last sample
    assert m["rotor_speed_distortion_from_s"] == pytest.approx(0.4)  # from the event (0.5 s) on
    n = sum(1 for _ in read_ros2_messages(str(next(bag.glob("*.mcap")))))
    assert n == len(b.messages)
    if name.startswith("mpc"):
        assert m["mpc"]["fallbacks"] == 0 and m["mpc"]["max_droop_tracking_error_pu"] < 1e-6


def _publisher_node(topic="/chatter", n=30):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import String
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("talker", context=ctx)
    pub = node.create_publisher(String, topic, 10)
    return ctx, node, pub, String


@pytest.mark.graph
def test_recorder_finalises_on_sigterm(tmp_path):
    """SIGTERM (what a process manager sends): a complete bag that rosbags opens."""
    import rclpy
    from rosbags.rosbag2 import Reader
    from wfc_ros.tools.graph import NODE_MODULES, Children, node_command
    from wfc_ros.ros.params_file import write_params_file
    pf = tmp_path / "r.yaml"
    write_params_file(pf, {"recorder": {"bag_path": str(tmp_path / "bag"), "topics": ["/chatter"]}})
    ctx, node, pub, String = _publisher_node()
    try:
        with Children(tmp_path / "logs") as ch:
            rec = ch.start("recorder", node_command(NODE_MODULES["recorder"], pf, "recorder"))
            end = time.monotonic() + 30
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                time.sleep(0.05)
            time.sleep(0.3)
            for i in range(30):
                pub.publish(String(data=f"m{i}"))
                time.sleep(0.01)
            time.sleep(0.5)
            os.killpg(rec.pid, signal.SIGTERM)
            assert rec.wait(timeout=10) == 0
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    with Reader(tmp_path / "bag") as r:  # needs the footer and summary: a finalised bag
        assert [c.topic for c in r.connections] == ["/chatter"]
        assert r.message_count == 30
    assert read_bag(tmp_path / "bag").problems == []


def test_recorder_skips_an_unknown_type_with_a_warning(tmp_path, monkeypatch):
    import rclpy
    from rclpy.context import Context
    import wfc_ros.ros.recorder_node as rn
    real = rn.msg_text

    def fake(type_name):
        if type_name == "std_msgs/msg/String":
            raise LookupError("no .msg file for std_msgs/msg/String (test)")
        return real(type_name)
    monkeypatch.setattr(rn, "msg_text", fake)
    ctx2, talker, pub, String = _publisher_node("/unknown_type")
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        from rclpy.parameter import Parameter
        node = rn.RecorderNode(context=ctx, parameter_overrides=[Parameter("bag_path", value=str(tmp_path / "bag"))])
        end = time.monotonic() + 10
        while "/unknown_type" not in node.skipped and time.monotonic() < end:
            node.discover()
            time.sleep(0.1)
        assert "/unknown_type" in node.skipped and "/unknown_type" not in node.subs
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        talker.destroy_node()
        rclpy.shutdown(context=ctx2)


def test_export_skips_a_type_it_cannot_decode(tmp_path):
    d = raw_mcap(tmp_path / "foreign", "/bar", ("foo_msgs/msg/Bar", b"int32 x\n"),
                 b"\x00\x01\x00\x00\x05\x00\x00\x00")
    r = run_cli("bag", "export", d, "--out", tmp_path / "csv")
    assert r.returncode == 0
    assert "/bar: cannot decode foo_msgs/msg/Bar" in r.stderr and "skipped" in r.stderr
    assert not (tmp_path / "csv" / "bar.csv").exists()


def test_a_split_appended_to_a_bag_is_read_with_it_and_the_gap_is_shown(tmp_path):
    """A restarted recorder adds a split (append): one bag, both files in metadata.yaml order,
    and `wfc bag info` shows the splits, the time between them and the grid steps missing."""
    from rclpy.serialization import serialize_message

    from msg_schemas.msg import GridState
    from wfc_ros.tools import bag_tools

    def grid(step):
        m = GridState()
        m.step = step
        m.header.stamp.sec, m.header.stamp.nanosec = step // 10, (step % 10) * 100_000_000
        return serialize_message(m)

    d = tmp_path / "bag"
    w = BagWriter(d)
    w.add_topic("/grid/state", "msg_schemas/msg/GridState")
    for k in range(10):
        w.write("/grid/state", k * 100_000_000, grid(k))
    w.close()
    with pytest.raises(FileExistsError):
        BagWriter(d)   # without append, an existing bag is refused
    w = BagWriter(d, append=True)
    w.add_topic("/grid/state", "msg_schemas/msg/GridState")
    for k in range(15, 20):
        w.write("/grid/state", k * 100_000_000, grid(k))
    w.close()
    import yaml
    meta = yaml.safe_load((d / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"] and meta["message_count"] == 15
    assert meta["topics_with_message_count"][0]["message_count"] == 15
    assert meta["duration"]["nanoseconds"] == 1_900_000_000
    b = read_bag(d)
    assert not b.problems and [int(deserialize(m).step) for m in b.messages] == [*range(10), *range(15, 20)]
    i = bag_tools.info(b)
    assert [s["messages"] for s in i["splits"]] == [10, 5]
    assert i["split_gaps"][0]["gap_s"] == pytest.approx(0.6)
    assert i["grid_steps_missing"] == [[10, 14]]


def test_the_event_is_found_in_the_recorded_grid_states():
    """A load step by its load jump; a generator trip (the load set-point stays) by its RoCoF
    jump, dated at the start of the step whose RoCoF jumped; wind alone finds none."""
    from types import SimpleNamespace as S
    from wfc_ros.tools.bag_tools import event_time_s
    calm = [S(p_load_mw=1000.0 + 0.1 * k, rocof_hz_per_s=0.002 * (-1) ** k) for k in range(30)]
    assert event_time_s(calm, 0.1) is None
    step = [S(p_load_mw=1000.0 if k < 5 else 1050.0, rocof_hz_per_s=0.0 if k < 6 else -0.2) for k in range(30)]
    assert event_time_s(step, 0.1) == pytest.approx(0.5)
    trip = [S(p_load_mw=1000.0, rocof_hz_per_s=0.003 if k <= 10 else -0.7) for k in range(30)]
    assert event_time_s(trip, 0.1) == pytest.approx(1.0)


def test_a_record_from_before_fields_were_appended_reads_them_as_zero():
    """Messages grow by appending fields (msg_schemas/README.md): a bag recorded before
    TurbineGroupState.inertia_s or MpcStatus's model counts existed is still read."""
    import struct
    from rclpy.serialization import serialize_message
    from msg_schemas.msg import MpcStatus, TurbineGroupState
    from wfc_ros.ros.bag import BagMessage

    def before(data: bytes, last_field: bytes) -> bytes:   # the record as it ended at last_field
        return data[:data.index(last_field) + len(last_field)]

    m = TurbineGroupState(group_id=2, omega_r_pu=[1.1], commands_stale=123457, inertia_s=4.3)
    old = before(serialize_message(m), struct.pack("<I", 123457))
    back = deserialize(BagMessage("/farm/group_2/state", "msg_schemas/msg/TurbineGroupState", 0, old))
    assert (back.group_id, list(back.omega_r_pu), back.commands_stale, back.inertia_s) == (2, [1.1], 123457, 0.0)
    s = MpcStatus(step=5, fallback_reason="x", cost_slack=1.2345, groups_on_droop_share=[1], models_accepted=3,
                  last_model_rejection="group 1: y")
    data = serialize_message(s)
    back = deserialize(BagMessage("/mpc/status", "msg_schemas/msg/MpcStatus", 0, before(data, struct.pack("<d", 1.2345))))
    assert (back.step, back.fallback_reason, back.cost_slack, list(back.groups_on_droop_share), back.models_accepted,
            back.last_model_rejection) == (5, "x", 1.2345, [], 0, "")
    now = deserialize(BagMessage("/mpc/status", "msg_schemas/msg/MpcStatus", 0, data))
    assert (list(now.groups_on_droop_share), now.models_accepted, now.last_model_rejection) == ([1], 3, "group 1: y")
    with pytest.raises(Exception):
        deserialize(BagMessage("/mpc/status", "msg_schemas/msg/MpcStatus", 0, b"\x00\x01\x00\x00\x05"))
