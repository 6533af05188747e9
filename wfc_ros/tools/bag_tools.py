"""Offline analysis of recorded bags (no DDS): info, metrics, plots, CSV export, and the live
view's derived channels written beside a bag."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from wfc_ros.ros.bag import VIEW_CHANNELS_FILE, BagContents, bag_files, deserialize

GRID_TYPE = "msg_schemas/msg/GridState"
GROUP_TYPE = "msg_schemas/msg/TurbineGroupState"
STATUS_TYPE = "msg_schemas/msg/MpcStatus"


def info(bag: BagContents) -> dict:
    f = bag_files(bag.path) if Path(bag.path).is_dir() else [Path(bag.path)]
    topics = bag.topics()
    t0 = min((t["first_ns"] for t in topics.values()), default=0)
    t1 = max((t["last_ns"] for t in topics.values()), default=0)
    splits = []
    for name, a, b in bag.splits:
        times = [m.log_time_ns for m in bag.messages[a:b]]
        splits.append({"file": name, "messages": b - a, "first_s": min(times, default=0) * 1e-9,
                       "last_s": max(times, default=0) * 1e-9})
    # a recorder restarted by its supervisor adds a split: the gap is the time it was down
    gaps = [{"after": s0["file"], "gap_s": s1["first_s"] - s0["last_s"]} for s0, s1 in zip(splits, splits[1:])]
    return {"path": str(bag.path), "messages": len(bag.messages), "duration_s": (t1 - t0) * 1e-9,
            "size_bytes": sum(p.stat().st_size for p in f),
            "topics": {k: {"type": v["type"], "count": v["count"]} for k, v in sorted(topics.items())},
            "splits": splits, "split_gaps": gaps, "grid_steps_missing": _missing_steps(bag),
            "problems": bag.problems}


def _missing_steps(bag: BagContents) -> list:
    """[first, last] ranges of /grid/state steps absent between the first and the last recorded."""
    steps = sorted({int(m.step) for _, m in _decoded(bag, GRID_TYPE)})
    return [[a + 1, b - 1] for a, b in zip(steps, steps[1:]) if b > a + 1]


def _decoded(bag: BagContents, type_name: str):
    out = []
    for m in bag.messages:
        if m.type == type_name:
            out.append((m.topic, deserialize(m)))
    return out


def bag_kdf(bag: BagContents) -> float | None:
    """The K_df the bag's MPC ran with (its first /mpc/status), or None without one."""
    first = next((m for m in bag.messages if m.type == STATUS_TYPE), None)
    return float(deserialize(first).kdf_pu_per_hz) if first is not None else None


def write_view_channels(bag: BagContents, kdf_pu_per_hz: float | None = None, out: Path | None = None) -> dict:
    """The live view's derived channels (/view/farm_response, /view/group_<id>/rotor_speed) of
    a recorded run, computed as the view computes them (wfc_ros.core.view.FarmView, fed the
    bag's grid and group states in log-time order), written as JSON with their JSON Schemas to
    ``out`` (default: view_channels.mcap in the bag's directory). Opened in Foxglove together
    with the bag, the shipped layout shows a recording as it shows the live graph. K_df: the
    bag's MPC's, else ``kdf_pu_per_hz`` (ValueError if neither). A state that does not decode
    is skipped and counted. Returns the file, K_df, each channel's message count and the
    states not decoded."""
    from mcap.writer import CompressionType, Writer
    from wfc_ros.core import view
    kdf = bag_kdf(bag)
    source = "the bag's /mpc/status"
    if kdf is None:
        if kdf_pu_per_hz is None:
            raise ValueError(f"{bag.path}: no /mpc/status to take K_df from: give it (--kdf)")
        kdf, source = float(kdf_pu_per_hz), "given"
    path = Path(bag.path)
    out = Path(out) if out is not None else (path if path.is_dir() else path.parent) / VIEW_CHANNELS_FILE
    farm = view.FarmView(kdf)
    states = sorted((m for m in bag.messages if m.type in (GRID_TYPE, GROUP_TYPE)), key=lambda m: m.log_time_ns)
    schemas = {view.RESPONSE_TOPIC: view.FARM_RESPONSE_SCHEMA}
    counts: dict = {}
    undecoded = 0
    tmp = out.with_suffix(".mcap.tmp")
    with open(tmp, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library="wfc_ros")
        ids = {}
        for m in states:
            try:
                msg = deserialize(m)
            except Exception:  # noqa: BLE001 - rclpy's RMWError: bytes of no known definition, skipped and counted
                undecoded += 1
                continue
            for channel, payload, t_ns in farm.derive(m.topic, msg):
                if channel not in ids:
                    schema = schemas.get(channel, view.ROTOR_SPEED_SCHEMA)
                    sid = w.register_schema(name=schema["title"], encoding="jsonschema",
                                            data=json.dumps(schema).encode())
                    ids[channel] = w.register_channel(topic=channel, message_encoding="json", schema_id=sid)
                w.add_message(ids[channel], log_time=t_ns, data=json.dumps(payload).encode(), publish_time=t_ns)
                counts[channel] = counts.get(channel, 0) + 1
        w.finish()
    tmp.replace(out)
    return {"file": str(out), "kdf_pu_per_hz": kdf, "kdf_from": source, "channels": dict(sorted(counts.items())),
            "messages_not_decoded": undecoded}


LOAD_JUMP_SHARE = 5e-3        # of the initial load: frequency dependence alone moves it far less per step
ROCOF_JUMP_HZ_PER_S = 0.05    # between two steps; wind alone moved it at most 4.2 mHz/s (paper case, 14-bus, Kundur)


def event_time_s(grid_states, dt: float) -> float | None:
    """The recorded run's event: the first jump of the load by more than LOAD_JUMP_SHARE (a
    load step) or, with none, the first jump of the RoCoF by more than ROCOF_JUMP_HZ_PER_S (a
    generator trip: the load set-point stays). A sample's RoCoF is that of the step ending at
    it, so a RoCoF jump at k dates the event at k - 1."""
    load = [m.p_load_mw for m in grid_states]
    jumps = [k for k in range(1, len(load)) if abs(load[k] - load[k - 1]) > LOAD_JUMP_SHARE * abs(load[0])]
    if jumps:
        return jumps[0] * dt
    rocof = [m.rocof_hz_per_s for m in grid_states]
    jumps = [k for k in range(1, len(rocof)) if abs(rocof[k] - rocof[k - 1]) > ROCOF_JUMP_HZ_PER_S]
    return (jumps[0] - 1) * dt if jumps else None


def run_log(bag: BagContents, keep=None):
    """The RunLog of a recorded run (grid and group states; repeated stamps kept once).
    ``keep(msg)``: which decoded grid and group states to use (default all)."""
    from wfc_ros.ros.convert import log_from_messages
    keep = keep or (lambda m: True)
    grid = {int(m.step): m for _, m in _decoded(bag, GRID_TYPE) if keep(m)}
    if not grid:
        raise ValueError(f"{bag.path}: no {GRID_TYPE} messages")
    steps = sorted(grid)
    dt = (grid[steps[1]].header.stamp.sec + grid[steps[1]].header.stamp.nanosec * 1e-9) / steps[1] if len(steps) > 1 and steps[1] else 0.1
    groups = {}
    for _, m in _decoded(bag, GROUP_TYPE):
        if not keep(m):
            continue
        k = round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / dt)
        groups.setdefault(int(m.group_id), {})[k] = m
    k_end = max(k for k in steps if all(k in g for g in groups.values()))
    log = log_from_messages(dt, grid, groups, k_end)
    log.event_time_s = event_time_s([grid[k] for k in range(k_end + 1)], dt)
    log.kdf_pu_per_hz = bag_kdf(bag)
    return log


def metrics(bag: BagContents) -> dict:
    from wfc_ros.core.metrics import mpc_summary
    from wfc_ros.ros.convert import status_dict
    from wfc_ros.core.metrics import run_metrics
    log = run_log(bag)
    m = run_metrics(log)
    status = [status_dict(s) for _, s in _decoded(bag, STATUS_TYPE)]
    if status:
        m["mpc"] = mpc_summary(status, log.dt_s)
    if bag.problems:
        m["problems"] = bag.problems
    return m


def export_csv(bag: BagContents, out: Path) -> list:
    """One CSV per topic: log time, then the message's fields flattened (arrays as JSON)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    by_topic = {}
    for m in bag.messages:
        by_topic.setdefault(m.topic, []).append(m)
    for topic, msgs in sorted(by_topic.items()):
        rows = []
        for m in msgs:
            try:
                obj = deserialize(m)
            except (ImportError, AttributeError, ValueError) as exc:
                bag.problems.append(f"{topic}: cannot decode {m.type}: {exc}; skipped")
                break
            rows.append({"log_time_ns": m.log_time_ns, **_flatten(obj)})
        if not rows:
            continue
        f = out / (topic.strip("/").replace("/", "__") + ".csv")
        with open(f, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        written.append(f.name)
    return written


def _flatten(obj, prefix=""):
    out = {}
    for name in obj.get_fields_and_field_types():
        v = getattr(obj, name)
        key = f"{prefix}{name}"
        if hasattr(v, "get_fields_and_field_types"):
            out.update(_flatten(v, key + "."))
        elif isinstance(v, (list, tuple, np.ndarray)) or hasattr(v, "tolist"):
            out[key] = json.dumps(_plain(v))
        else:
            out[key] = _plain(v) if isinstance(v, bytes) else v
    return out


def _plain(x):
    """A field as JSON: strings, numbers, byte fields (DiagnosticStatus.level) as integers,
    sequences as lists, nested messages as objects."""
    if isinstance(x, str):
        return x
    if isinstance(x, bytes):
        return int.from_bytes(x, "little")
    if hasattr(x, "get_fields_and_field_types"):
        return {n: _plain(getattr(x, n)) for n in x.get_fields_and_field_types()}
    if isinstance(x, (list, tuple, np.ndarray)) or hasattr(x, "tolist"):
        return [_plain(e) for e in list(x)]
    return float(x)


def plot(bag: BagContents, out: Path) -> list:
    """Frequency, farm power and each group's rotor speed of one recorded run, as PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    log = run_log(bag)
    out.mkdir(parents=True, exist_ok=True)
    a = log.arrays()
    panels = [("frequency_hz", "frequency [Hz]"), ("p_wind_mw", "farm power [MW]")]
    panels += [(f"g{g}_omega_r_pu", f"group {g} rotor speed [pu]") for g in sorted(log.groups)]
    written = []
    for col, label in panels:
        fig, ax = plt.subplots(figsize=(6, 3.2))
        y = a[col]
        ax.plot(a["t_s"], y if y.ndim == 1 else y.mean(axis=1))
        ax.set_xlabel("time [s]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        name = f"{col}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        written.append(name)
    return written
