"""rclpy glue shared by every node: parameters from a schema, QoS, stamps, and main()."""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from typing import Callable, Mapping

import rclpy
import rclpy.executors
import rclpy.signals
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from wfc_ros.core.params import Param, ParamError
from wfc_ros.ros.dds_env import use_dds_profile
from wfc_ros.ros.params_file import load_node_params

# Lock-step data (states, grid samples): reliable, deep enough that a slow recorder or
# collector loses nothing while the simulation runs ahead.
QOS_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Commands: reliable, keep-last 1 (only the newest P_ref matters), with a deadline: a
# publisher offers a P_ref at least every COMMAND_DEADLINE_S of wall time, and a subscriber
# is told (a DDS deadline-missed event) when none came. The fallback itself is decided by
# each turbine group's command_timeout_s.
COMMAND_DEADLINE_S = 0.5
QOS_COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                         deadline=Duration(seconds=COMMAND_DEADLINE_S))
# The identifier's progress: reliable, keep-last 1 (only the newest counts), volatile.
QOS_PROGRESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Models: reliable, transient local, keep-last 1 (a late joiner gets the latest model at once).
QOS_MODEL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


# /diagnostics: reliable, keep-last 10, volatile (what diagnostic_updater publishes with).
QOS_DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def offered(qos: QoSProfile, depth: int = 1000) -> QoSProfile:
    """The publisher side of ``qos``: transient local, keeping the last ``depth`` samples, so a
    reader that asks for transient local (a restarted recorder) gets what it missed while it was
    down. Volatile readers (turbines, MPC) are compatible and get only new samples."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, qos.depth), reliability=qos.reliability,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=qos.deadline)


# messages this process published, per topic (counted(pub)); logged at exit as
# "published: {...}", so a fault campaign counts what a bag lost from the publishers' side
PUBLISHED: dict[str, int] = {}


def counted(pub):
    """``pub`` with its publish() counted in PUBLISHED."""
    send, topic = pub.publish, pub.topic_name

    def publish(msg):
        send(msg)
        PUBLISHED[topic] = PUBLISHED.get(topic, 0) + 1
    pub.publish = publish
    return pub


class Diagnostics:
    """Publish ``tasks()`` (a list of (component, wfc_ros.core.diagnostics.Status)) as a DiagnosticArray on
    /diagnostics every ``period_s`` (1 Hz), like diagnostic_updater.Updater."""

    def __init__(self, node: Node, tasks: Callable[[], list], hardware_id: str = "", period_s: float = 1.0):
        self.node, self.tasks, self.hardware_id = node, tasks, hardware_id or node.get_name()
        self.pub = counted(node.create_publisher(DiagnosticArray, "/diagnostics", offered(QOS_DIAGNOSTICS, 30)))
        self.timer = node.create_timer(period_s, self.publish)

    def publish(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = self.node.get_clock().now().to_msg()
        for component, st in self.tasks():
            d = DiagnosticStatus(level=bytes([st.level]), name=f"{self.node.get_name()}: {component}",
                                 message=st.message, hardware_id=self.hardware_id)
            d.values = [KeyValue(key=str(k), value=str(v)) for k, v in st.values.items()]
            arr.status.append(d)
        self.pub.publish(arr)


def params_files_from_argv(argv) -> list[str]:
    out, it = [], iter(argv)
    for a in it:
        if a == "--params-file":
            out.append(next(it, ""))
    return out


def prevalidate(argv, node_name: str, schema: Mapping[str, Param]) -> None:
    """Check every --params-file with our schema before rcl reads it, so that a bad file
    stops the node with a message naming the file and the field."""
    for path in params_files_from_argv(argv):
        load_node_params(path, node_name, schema)


def declare_params(node: Node, schema: Mapping[str, Param],
                   on_change: Callable[[dict], None] | None = None, runtime=None) -> dict:
    """Declare every parameter (dynamically typed, so 10 and 10.0 both work), validate the
    values the node received, and reject invalid changes at run time with a reason. With
    ``runtime`` (names), a change of any other parameter is refused as fixed at start-up."""
    values = {}
    for name, p in schema.items():
        desc = ParameterDescriptor(
            description=f"{p.doc} [{p.unit}]" + (f" (source: {p.source})" if p.source else ""),
            dynamic_typing=True)
        value = node.declare_parameter(name, p.default, desc).value
        try:
            values[name] = p.check(value)
        except ValueError as exc:
            raise ParamError(f"node '{node.get_name()}': parameter '{name}': {exc}") from None

    def callback(params):
        new = {}
        for prm in params:
            if prm.name not in schema:
                continue
            try:
                new[prm.name] = schema[prm.name].check(prm.value)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=f"{prm.name}: {exc}")
        fixed = sorted(set(new) - set(runtime)) if runtime is not None else []
        if fixed:
            return SetParametersResult(successful=False, reason=f"{', '.join(fixed)}: fixed at start-up "
                                                                "(restart the node to change)")
        if on_change and new:
            reason = on_change(new)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        values.update(new)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
    return values


def guard_lifecycle_service(node) -> None:
    """rclpy raises inside the change_state service (and stops the executor) when a transition
    id is not available from the current state: answer success = false instead."""
    from lifecycle_msgs.srv import ChangeState

    for srv in node.services:
        if srv.srv_type is ChangeState:
            inner = srv.callback

            def guarded(req, resp, inner=inner):
                try:
                    return inner(req, resp)
                except RCLError as exc:
                    node.get_logger().warning(f"lifecycle transition {req.transition.id} refused: "
                                              f"{str(exc).splitlines()[0]}")
                    resp.success = False
                    return resp
            srv.callback = guarded


def apply_thread_priority(node, priority: int) -> str:
    """set_thread_priority for a node's executable, logged; returns what the threads run under.
    A node built inside another process does not call it, and leaves that process alone."""
    applied, scheduling = set_thread_priority(priority)
    if priority and not applied:
        node.get_logger().warning(f"thread_priority {priority}: {scheduling}")
    elif applied:
        node.get_logger().info(f"scheduling: {scheduling}")
    return scheduling


def _thread_ids() -> list[int]:
    """This process's threads (0, the calling thread only, without /proc)."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def set_thread_priority(priority: int) -> tuple[bool, str]:
    """Put every thread of this process (the executor's, which runs the callbacks and the QP
    step, and the middleware's; threads started later inherit it) under SCHED_FIFO at
    ``priority`` (1..99; 0 = leave them at SCHED_OTHER), like `chrt -a -f -p`. ros2_control's
    controller_manager has the same thread_priority. Returns (applied, what the threads run under)."""
    if priority <= 0:
        return False, "SCHED_OTHER (thread_priority 0)"
    for tid in _thread_ids():
        try:
            # children this process starts go back to SCHED_OTHER
            os.sched_setscheduler(tid, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
        except (OSError, AttributeError) as exc:
            return False, (f"SCHED_OTHER: SCHED_FIFO {priority} refused ({exc}); it needs CAP_SYS_NICE "
                           "or an rtprio limit (ulimit -r, /etc/security/limits.conf)")
    return True, f"SCHED_FIFO {priority}"


def set_niceness(niceness: int) -> int:
    """Raise every thread of this process to at least ``niceness`` (0..19; Linux keeps a nice
    value per thread, and threads started later inherit their creator's), like `renice` on
    the process; returns the calling thread's value after it. A process that is nicer already
    is left as it is."""
    for tid in _thread_ids():
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) < niceness:
                os.setpriority(os.PRIO_PROCESS, tid, niceness)
        except (ProcessLookupError, PermissionError):
            continue  # a thread that ended meanwhile
    return os.getpriority(os.PRIO_PROCESS, 0)


def node_name_from_argv(argv, default: str) -> str:
    """The node name after a `-r __node:=NAME` remap, as rcl resolves it."""
    name = default
    for a in argv:
        if a.startswith("__node:=") or a.startswith("__name:="):
            name = a.split(":=", 1)[1]
    return name


ACK_TIMEOUT_S = 0.5  # on the way out, for every reader to acknowledge what was published
TEARDOWN_TIMEOUT_S = 3  # then at most this for the DDS teardown, in s (wfc up stops a node after 5 s)


def deliver_pending(node: Node, timeout_s: float = ACK_TIMEOUT_S) -> bool:
    """Wait (at most timeout_s in all) until every matched reader acknowledged every reliable
    publisher's samples: a process that exits with a sample still unacknowledged loses it for
    a reader that missed the first transmission (e.g. the recorder of the last grid step)."""
    end = time.monotonic() + timeout_s
    ok = True
    for pub in list(node.publishers):
        left = end - time.monotonic()
        try:
            ok = pub.wait_for_all_acked(Duration(seconds=max(0.0, left))) and ok
        except (RCLError, RuntimeError):
            ok = False
    return ok


def run_node(make_node: Callable[[list], Node], default_name: str, schema: Mapping[str, Param],
             argv=None) -> int:
    """Conventional main: init, spin until done or Ctrl-C/SIGTERM, deliver what was published
    (and let the node drain, ``node.drain(executor)``), shut down; bad parameters exit 2."""
    argv = sys.argv if argv is None else argv
    node_name = node_name_from_argv(argv, default_name)
    try:
        prevalidate(argv, node_name, schema)
    except ParamError as exc:
        print(f"[{node_name}] error: {exc}", file=sys.stderr)
        return 2
    # our own SIGINT/SIGTERM handling: the loop below ends and the context stays valid, so
    # the last samples can still be delivered (rclpy's handler shuts the context down at once,
    # and once raised KeyboardInterrupt inside destroy_node: exit -2)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *a: stop.append(True))
    use_dds_profile()
    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = make_node(argv)
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not stop and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=0.1)
        code = getattr(node, "exit_code", 0)
        if rclpy.ok():
            if hasattr(node, "drain"):
                node.drain(executor)
            deliver_pending(node)
        if PUBLISHED:
            node.get_logger().info("published: " + json.dumps(dict(sorted(PUBLISHED.items()))))
    except ParamError as exc:
        print(f"[{node_name}] error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except RCLError:
        if rclpy.ok():
            raise
        code = 0  # the context was shut down while the executor waited
    finally:
        # the node's work is done (delivered and counted): a DDS teardown that hangs (seen twice
        # in a few thousand exits, after "published:") must not hold the process. SIGALRM with
        # its default action ends it even while a C++ call holds the interpreter.
        if node is not None and hasattr(node, "close_outputs"):
            node.close_outputs()      # files first (the recorder's bag), outside the bound
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.alarm(TEARDOWN_TIMEOUT_S)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        signal.alarm(0)
    return code
