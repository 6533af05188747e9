"""A client of the Foxglove WebSocket protocol (its public spec, foxglove/ws-protocol), for the
view's tests and benchmarks: server info and channel advertisements in, subscriptions out,
binary message data in. It speaks what the Foxglove app speaks to `view_node`."""
from __future__ import annotations

import json
import struct
import time

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01   # binary frame: op, uint32 subscription id, uint64 log time, payload


def wait_for_port(port: int, timeout_s: float, host: str = "127.0.0.1", alive=None, idle=None) -> bool:
    """True once ``host:port`` accepts a connection within ``timeout_s``; False at the timeout
    or when ``alive()`` says the server's process is gone. idle(): called between attempts."""
    import socket
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            socket.create_connection((host, int(port)), timeout=0.5).close()
            return True
        except OSError:
            if alive is not None and not alive():
                return False
            (idle or (lambda: time.sleep(0.1)))()
    return False


class FoxgloveClient:
    def __init__(self, port: int, host: str = "127.0.0.1", timeout_s: float = 60.0, keep: bool = True):
        """Connect (retrying until ``timeout_s``: the server may still be starting). keep:
        store each message's payload (else only count them)."""
        from websockets.sync.client import connect
        end = time.monotonic() + timeout_s
        while True:
            try:
                self.ws = connect(f"ws://{host}:{port}", subprotocols=SUBPROTOCOLS, open_timeout=2, legacy=True)
                break
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        self.keep = keep
        self.info, self.channels, self.messages, self.subs, self.received = None, {}, {}, {}, 0

    def pump(self, seconds: float, until=None) -> bool:
        """Read for ``seconds``, or until ``until()`` holds; False once the server has closed."""
        from websockets.exceptions import ConnectionClosed
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            try:
                frame = self.ws.recv(timeout=0.1)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return False
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    self.info = msg
                elif msg["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in msg["channels"]})
            elif frame[0] == MESSAGE_DATA:
                self.received += 1
                if self.keep:
                    sub, _ = struct.unpack_from("<IQ", frame, 1)
                    self.messages.setdefault(self.subs[sub], []).append(bytes(frame[13:]))
        return True

    def subscribe(self, *topics) -> None:
        """Subscribe to these advertised topics (all of them not yet subscribed, without any)."""
        topics = topics or [t for t in self.channels if t not in self.subs.values()]
        subs = []
        for topic in topics:
            sid = len(self.subs) + 1
            self.subs[sid] = topic
            subs.append({"id": sid, "channelId": self.channels[topic]["id"]})
        if subs:
            self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def decode(self, topic: str) -> list:
        """The topic's kept messages, decoded with the schema its channel advertised (CDR with a
        ros2msg schema; JSON)."""
        ch = self.channels[topic]
        raw = self.messages.get(topic, [])
        if ch["encoding"] == "json":
            return [json.loads(m) for m in raw]
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory
        schema = Schema(id=1, name=ch["schemaName"], encoding=ch["schemaEncoding"], data=ch["schema"].encode())
        dec = DecoderFactory().decoder_for(ch["encoding"], schema)
        return [dec(m) for m in raw]

    def close(self) -> None:
        self.ws.close()


def watch_everything(port: int, stop=lambda: False) -> int:
    """What the Foxglove app does with the layout open: subscribe to every channel advertised,
    read until the server closes or ``stop()``; returns the message frames received."""
    c = FoxgloveClient(port, keep=False)
    while not stop() and c.pump(0.1):
        c.subscribe()          # whatever is advertised and not yet subscribed
    c.close()
    return c.received


if __name__ == "__main__":   # python -m wfc_ros.tools.view_client PORT: a client in its own process
    import signal
    import sys
    stopped = []
    signal.signal(signal.SIGTERM, lambda *a: stopped.append(True))
    print(watch_everything(int(sys.argv[1]), lambda: bool(stopped)), flush=True)
