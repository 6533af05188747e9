"""rosbag2 bags in MCAP storage, written and read without ROS (the core of the recorder).

A bag is a directory with ``metadata.yaml`` (rosbag2 format, version 9) and one ``.mcap``
file: profile ``ros2``, one schema per message type in ``ros2msg`` encoding with every
dependency embedded (so that readers need nothing else), CDR messages, zstd-compressed
chunks. The writer finishes a chunk and rewrites metadata.yaml at least every
``flush_period_s``, so a process killed with SIGKILL loses at most that much, and what it
wrote stays readable (``read_messages`` reads a bag without its MCAP footer).
"""
from __future__ import annotations

import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

SEP = "=" * 80
_BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
            "uint32", "int64", "uint64", "string", "wstring"}


def share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return dirs + [Path(sys.prefix) / "share"]


def msg_text(type_name: str) -> str:
    """The .msg definition of 'pkg/msg/Type' (or 'pkg/Type') from the installed share dirs."""
    pkg, _, name = _split(type_name)
    for d in share_dirs():
        f = d / pkg / "msg" / f"{name}.msg"
        if f.exists():
            return f.read_text()
    raise LookupError(f"no .msg file for {type_name} under {', '.join(map(str, share_dirs()))}")


def _split(type_name: str):
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise ValueError(f"not a message type name: {type_name!r}")


def _field_types(text: str, pkg: str) -> list[str]:
    """Non-builtin field types of a .msg text, as 'pkg/Type' (constants skipped)."""
    out = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in tokens[1]:
            continue  # blank, comment, or a constant (NAME=value)
        t = re.sub(r"\[.*\]$", "", tokens[0])
        t = t.split("<=", 1)[0]
        if t in _BUILTIN:
            continue
        out.append(t if "/" in t else ("std_msgs/Header" if t == "Header" else f"{pkg}/{t}"))
    return out


def ros2msg_schema(type_name: str) -> str:
    """The main definition followed by every dependency, as MCAP's ros2msg encoding wants."""
    pkg, _, name = _split(type_name)
    main = msg_text(type_name)
    seen, order, todo = {f"{pkg}/{name}"}, [], _field_types(main, pkg)
    while todo:
        t = todo.pop(0)
        p, _, n = _split(t)
        key = f"{p}/{n}"
        if key in seen:
            continue
        seen.add(key)
        text = msg_text(key)
        order.append((key, text))
        todo += _field_types(text, p)
    parts = [main.rstrip("\n")]
    for key, text in order:
        parts += [SEP, f"MSG: {key}", text.rstrip("\n")]
    return "\n".join(parts) + "\n"


_INFINITE = {"sec": 2147483647, "nsec": 4294967295}


def qos_profile(reliable: bool = True, transient_local: bool = False, depth: int = 1000) -> dict:
    """One offered QoS profile in rosbag2's metadata (version 9) form."""
    return {"history": "keep_last", "depth": depth, "reliability": "reliable" if reliable else "best_effort",
            "durability": "transient_local" if transient_local else "volatile",
            "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False}


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list = field(default_factory=list)
    count: int = 0


@dataclass
class BagWriter:
    """Write a rosbag2 MCAP bag: ``add_topic`` once per topic, then ``write`` CDR bytes."""

    path: Path
    flush_period_s: float = 1.0
    topics: dict = field(default_factory=dict)
    append: bool = False   # add a split (a new .mcap file) to an existing bag instead of refusing it

    def __post_init__(self):
        self.path = Path(self.path)
        self._before = {"files": [], "counts": {}, "count": 0, "t0": None, "t1": None}
        if self.path.exists() and any(self.path.iterdir()):
            if not (self.append and (self.path / "metadata.yaml").exists()):
                raise FileExistsError(f"{self.path}: bag directory exists and is not empty")
            self._before = _previous_splits(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{self.path.name}_{len(self._before['files'])}.mcap"
        if (self.path / self.file_name).exists():
            raise FileExistsError(f"{self.path / self.file_name}: exists but metadata.yaml does not list it")
        self._fh = open(self.path / self.file_name, "wb")
        self._w = Writer(self._fh, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        self._w.start(profile="ros2", library="wfc_ros")
        self._schemas: dict[str, int] = {}
        self.t_first = None
        self.t_last = None
        self.count = 0
        self._last_flush = time.monotonic()
        self.closed = False
        self.custom = {"writer": "wfc_ros"}
        self.write_metadata()

    def add_topic(self, name: str, type_name: str, qos: list | None = None) -> None:
        """qos: the publishers' offered profiles (qos_profile dicts)."""
        if name in self.topics:
            return
        qos = qos if qos is not None else [qos_profile()]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(
                name=type_name, encoding="ros2msg", data=ros2msg_schema(type_name).encode())
        cid = self._w.register_channel(topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
                                       metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False)})
        self.topics[name] = _Topic(name, type_name, cid, qos)

    def write(self, topic: str, t_ns: int, data: bytes, publish_ns: int | None = None) -> None:
        tp = self.topics[topic]
        self._w.add_message(channel_id=tp.channel_id, log_time=int(t_ns), data=bytes(data),
                            publish_time=int(publish_ns if publish_ns is not None else t_ns), sequence=tp.count)
        tp.count += 1
        self.count += 1
        self.t_first = t_ns if self.t_first is None else min(self.t_first, t_ns)
        self.t_last = t_ns if self.t_last is None else max(self.t_last, t_ns)
        self.maybe_flush()

    def maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        self._w.flush()  # finishes the chunk in progress and writes it out
        self.write_metadata()
        self._last_flush = time.monotonic()

    def write_metadata(self) -> None:
        t0 = self.t_first or 0
        dur = (self.t_last - self.t_first) if self.t_first is not None else 0
        b = self._before  # the splits written before this one (append)
        starts = [t for t in (b["t0"], self.t_first) if t is not None]
        ends = [t for t in (b["t1"], self.t_last) if t is not None]
        counts = dict(b["counts"])
        for t in self.topics.values():
            counts[t.name] = {"meta": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                       "offered_qos_profiles": t.qos, "type_description_hash": ""},
                              "count": counts.get(t.name, {}).get("count", 0) + t.count}
        files = b["files"] + [{"path": self.file_name, "starting_time": {"nanoseconds_since_epoch": int(t0)},
                               "duration": {"nanoseconds": int(dur)}, "message_count": self.count}]
        info = {"rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(max(ends) - min(starts)) if starts else 0},
            "starting_time": {"nanoseconds_since_epoch": int(min(starts)) if starts else 0},
            "message_count": b["count"] + self.count,
            "topics_with_message_count": [{"topic_metadata": c["meta"], "message_count": c["count"]}
                                          for c in counts.values()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [f["path"] for f in files], "files": files,
            "custom_data": dict(self.custom), "ros_distro": "jazzy"}}
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump(info, sort_keys=False))
        os.replace(tmp, self.path / "metadata.yaml")

    def close(self) -> None:
        if self.closed:
            return
        self._w.finish()
        self._fh.close()
        self.write_metadata()
        self.closed = True


def _previous_splits(path: Path) -> dict:
    """The files, per-topic counts and time span metadata.yaml records for an existing bag."""
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    t0 = info["starting_time"]["nanoseconds_since_epoch"]
    return {"files": list(info.get("files") or []), "count": int(info.get("message_count", 0)),
            "counts": {t["topic_metadata"]["name"]: {"meta": t["topic_metadata"], "count": int(t["message_count"])}
                       for t in info.get("topics_with_message_count") or []},
            "t0": t0 if info.get("message_count") else None,
            "t1": t0 + info["duration"]["nanoseconds"] if info.get("message_count") else None}


# -- reading --------------------------------------------------------------------------------
VIEW_CHANNELS_FILE = "view_channels.mcap"   # the live view's derived channels beside a bag (bag_tools)


def bag_files(bag_dir: Path) -> list:
    """The bag's own .mcap files in a directory, in split order (view_channels.mcap left out)."""
    return sorted((f for f in Path(bag_dir).glob("*.mcap") if f.name != VIEW_CHANNELS_FILE),
                  key=lambda f: (len(f.name), f.name))


class BagError(ValueError):
    pass


@dataclass
class BagMessage:
    topic: str
    type: str
    log_time_ns: int
    data: bytes


@dataclass
class BagContents:
    path: Path
    metadata: dict | None
    schemas: dict          # type name -> (encoding, text)
    messages: list         # BagMessage, in file order
    problems: list         # what was wrong, readable text (file named)
    splits: list = field(default_factory=list)  # (file name, first, end index into messages), in order

    def topics(self) -> dict:
        out = {}
        for m in self.messages:
            t = out.setdefault(m.topic, {"type": m.type, "count": 0, "first_ns": m.log_time_ns, "last_ns": 0})
            t["count"] += 1
            t["first_ns"] = min(t["first_ns"], m.log_time_ns)
            t["last_ns"] = max(t["last_ns"], m.log_time_ns)
        return out


def _locate(bag: Path, problems: list) -> tuple[list, dict | None]:
    """([.mcap files, in order], parsed metadata.yaml or None) of a bag directory or .mcap file."""
    d = bag.parent if bag.is_file() else bag
    meta_file = d / "metadata.yaml"
    meta = None
    if meta_file.exists():
        try:
            meta = yaml.safe_load(meta_file.read_text())
        except yaml.YAMLError as exc:
            if not bag.is_file():
                problems.append(f"{meta_file}: malformed ({exc}); using the .mcap file in {bag}")
    if bag.is_file():
        return [bag], meta
    if meta_file.exists() and meta is not None:
        try:
            files = meta["rosbag2_bagfile_information"].get("relative_file_paths") or []
            there = [bag / f for f in files if (bag / f).exists()]
            if there:
                if len(there) < len(files):
                    problems.append(f"{meta_file}: lists {files}, {len(files) - len(there)} not found")
                return there, meta
            problems.append(f"{meta_file}: lists {files}, not found; using the .mcap files in {bag}")
        except (KeyError, TypeError, AttributeError) as exc:
            problems.append(f"{meta_file}: malformed ({exc!r}); using the .mcap files in {bag}")
    elif not meta_file.exists():
        problems.append(f"{bag}: no metadata.yaml; reading the .mcap files directly")
    found = bag_files(bag)
    if not found:
        raise BagError(f"{bag}: no .mcap file")
    return found, meta


def read_bag(bag: str | Path) -> BagContents:
    """Every readable message of a bag (directory or .mcap file), tolerating a missing
    footer (a writer killed mid-run), a truncated or corrupt tail, and a missing or broken
    metadata.yaml; each problem is reported, with the file named, in ``problems``. A bag of
    several splits (files) is read in metadata.yaml's order; ``splits`` says where each is."""
    bag = Path(bag)
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    problems: list[str] = []
    files, meta = _locate(bag, problems)
    schemas, msgs, splits = {}, [], []
    for f in files:
        first = len(msgs)
        _read_split(f, schemas, msgs, problems)
        splits.append((str(f.name), first, len(msgs)))
    f = files[0] if len(files) == 1 else bag
    if not msgs and not problems:
        problems.append(f"{f}: the bag holds no messages")
    missing = sorted({m.type for m in msgs} - set(schemas))
    if missing:
        problems.append(f"{f}: no schema for {missing}")
    return BagContents(bag, meta, schemas, msgs, problems, splits)


def _read_split(f: Path, schemas: dict, msgs: list, problems: list) -> None:
    """Append one .mcap file's readable messages (ids are per file)."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    channels, schema_ids = {}, {}
    with open(f, "rb") as fh:
        try:
            for rec in StreamReader(fh, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schema_ids[rec.id] = rec.name
                    schemas[rec.name] = (rec.encoding, rec.data.decode(errors="replace"))
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schema_ids.get(rec.schema_id, ""))
                elif isinstance(rec, Message):
                    if rec.channel_id not in channels:
                        problems.append(f"{f}: message on unknown channel {rec.channel_id}: skipped")
                        continue
                    topic, typ = channels[rec.channel_id]
                    msgs.append(BagMessage(topic, typ, rec.log_time, rec.data))
        except Exception as exc:  # noqa: BLE001 - any decoder error (struct, zstd, lz4, CRC) ends the readable part
            problems.append(f"{f}: stopped reading at a truncated or corrupt record ({type(exc).__name__}: {exc}); "
                            f"{len(msgs)} messages before it were read")


def deserialize(msg: BagMessage):
    """The rclpy message object of a CDR record (needs the type importable); decode_cdr."""
    return decode_cdr(msg.data, msg.type)


def decode_cdr(data: bytes, type_name: str):
    """The rclpy message object of CDR bytes of ``type_name``. A record of a type that has had
    fields appended since (msg_schemas/README.md: fields are added at the end, never renamed)
    is short of them: it is read with zeros after it, so that the added fields come back as
    0, empty arrays and empty strings."""
    from rclpy.serialization import deserialize_message
    cls = message_class(type_name)
    data = bytes(data)
    try:
        return deserialize_message(data, cls)
    except Exception as exc:  # noqa: BLE001 - rclpy's RMWError
        for pad in range(8, 8 * (APPENDED_FIELDS_MAX + 2), 8):
            try:
                return deserialize_message(data + bytes(pad), cls)
            except Exception:  # noqa: BLE001
                continue
        raise exc


APPENDED_FIELDS_MAX = 6   # how many 8-byte-aligned fields a record may lack and still be read


def message_class(type_name: str):
    import importlib
    pkg, sub, name = _split(type_name)
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
