"""The MPC node: operator parameters and fallbacks (the paper's closed loop through the graph: test_paper.py)."""
import sys

import numpy as np
import pytest

from msg_schemas.msg import GridState, TurbineGroupState
from wfc_ros.ros.convert import model_msg
from wfc_ros.ros.convert import to_time_msg


def state(gid, k, omega=1.0, wind=9.0, p_mppt=0.45, p_ref=0.45):
    m = TurbineGroupState()
    m.header.stamp = to_time_msg(int(k * 1e8))
    m.group_id = gid
    m.rated_power_mw = 75.0
    m.p_min_pu, m.p_max_pu, m.omega_min_pu, m.omega_max_pu = 0.1, 1.12, 0.7, 1.3
    m.omega_r_pu, m.wind_speed_mps, m.p_mppt_pu, m.p_ref_pu = [omega], [wind], [p_mppt], [p_ref]
    return m


def tick(k, df):
    g = GridState()
    g.header.stamp = to_time_msg(int(k * 1e8))
    g.step = k
    g.delta_f_hz = df
    return g


@pytest.fixture
def node():
    import rclpy
    from rclpy.context import Context
    from wfc_ros.ros.mpc_node import MpcNode

    ctx = Context()
    rclpy.init(context=ctx)
    n = MpcNode(context=ctx)
    n.trigger_configure()
    n.trigger_activate()
    out = {"status": [], "cmd": {}}
    n.status_pub.publish = out["status"].append
    for g, pub in n.pubs.items():
        pub.publish = lambda m, g=g: out["cmd"].__setitem__(g, m)
    yield n, out
    n.destroy_node()
    rclpy.shutdown(context=ctx)


@pytest.fixture(scope="module")
def group_models():
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.history import history_models
    from conftest import PAPER_CASE
    sc = load_scenario(PAPER_CASE, {})
    return history_models(sc, history_s=300.0, per_unit=False)


def feed_step(n, k, df):
    for g in (1, 2, 3):
        n.on_state(g, state(g, k))
    n.on_tick(tick(k, df))


def test_operator_parameters_take_effect_next_step_and_bad_ones_are_rejected(node, group_models):
    from rclpy.parameter import Parameter
    from wfc_ros.core.identification import GroupIdentifier, IDENT_PARAMS
    from wfc_ros.core.params import spec, validate
    n, out = node
    ident = GroupIdentifier(validate({}, spec(IDENT_PARAMS), "t"))
    for g in (1, 2, 3):
        n.on_model(g, model_msg(g, group_models[g][0], ident, 0))
    feed_step(n, 0, -0.1)
    s = out["status"][-1]
    assert s.policy == "mpc" and not s.fallback and abs(s.droop_tracking_error_pu) < 1e-9
    bad = n.set_parameters([Parameter("policy", value="pid")])[0]
    assert not bad.successful and "must be one of" in bad.reason
    bad = n.set_parameters([Parameter("kdf_pu_per_hz", value=-0.2)])[0]
    assert not bad.successful and "kdf_pu_per_hz" in bad.reason
    bad = n.set_parameters([Parameter("horizon_steps", value=50)])[0]
    assert not bad.successful and "fixed at start-up" in bad.reason
    assert n.set_parameters([Parameter("kdf_pu_per_hz", value=0.3)])[0].successful
    feed_step(n, 1, -0.1)
    s = out["status"][-1]
    assert s.kdf_pu_per_hz == 0.3 and abs(s.droop_tracking_error_pu) < 1e-9
    total = sum(np.asarray(out["cmd"][g].p_ref_pu)[0] - 0.45 for g in (1, 2, 3)) / 3
    assert total == pytest.approx(0.03, abs=1e-9)  # -K_df df = 0.3 * 0.1, rating-weighted
    assert n.set_parameters([Parameter("policy", value="mppt")])[0].successful
    feed_step(n, 2, -0.1)
    assert out["status"][-1].policy == "mppt"
    assert [out["cmd"][g].p_ref_pu[0] for g in (1, 2, 3)] == [0.45, 0.45, 0.45]


def test_missing_model_and_stale_group_fall_back_to_droop(node):
    n, out = node
    feed_step(n, 0, -0.1)
    s = out["status"][-1]
    assert s.fallback and "no model" in s.fallback_reason
    assert [out["cmd"][g].p_ref_pu[0] for g in (1, 2, 3)] == pytest.approx([0.47] * 3)
    assert all(out["cmd"][g].source == "mpc:mpc:fallback" for g in (1, 2, 3))
    # group 3 goes silent: after stale_after_s (3.5 steps) the tick is served with a flag
    for k in range(1, 6):
        for g in (1, 2):
            n.on_state(g, state(g, k))
        n.on_tick(tick(k, -0.1))
    reasons = [s.fallback_reason for s in out["status"]]
    assert any("stale measurement from groups [3]" in r for r in reasons)
    for s in out["status"]:
        assert s.fallback
    for g in (1, 2, 3):
        p = np.asarray(out["cmd"][g].p_ref_pu)
        assert np.all(np.isfinite(p)) and np.all((p >= 0.1) & (p <= 1.12))


def test_duplicated_out_of_order_and_bad_frequency_samples_are_rejected_and_counted(node):
    """A gateway that repeats, reorders or garbles frequency samples: each is refused with a
    reason, no step is taken twice, and the next good sample is served."""
    n, out = node
    feed_step(n, 0, -0.1)
    feed_step(n, 1, -0.1)
    assert [s.step for s in out["status"]] == [0, 1]
    n.on_tick(tick(1, -0.2))            # duplicate of a step already taken
    n.on_tick(tick(0, -0.2))            # out of order
    nan = tick(2, float("nan"))
    n.on_tick(nan)                      # non-finite
    wrong = tick(2, -0.1)
    wrong.frequency_hz, wrong.f_ref_hz = 49.5, 50.0   # delta_f says -0.1, frequency says -0.5
    n.on_tick(wrong)
    n.on_tick(tick(2, -9.0))            # out of range
    assert [s.step for s in out["status"]] == [0, 1]
    assert n.ctrl.rejected_ticks.total == 5
    assert "> 5 Hz" in n.ctrl.rejected_ticks.last_reason  # the last one: the bound is named
    diag = dict(n.diagnostics())
    assert diag["frequency input"].level_name == "WARN" and "5 frequency sample(s) rejected" in diag["frequency input"].message
    feed_step(n, 2, -0.1)
    assert [s.step for s in out["status"]] == [0, 1, 2]
    ok = tick(3, -0.1)
    ok.frequency_hz, ok.f_ref_hz = 49.9, 50.0   # consistent full sample is accepted
    for g in (1, 2, 3):
        n.on_state(g, state(g, 3))
    n.on_tick(ok)
    assert out["status"][-1].step == 3
    assert dict(n.diagnostics())["frequency input"].level_name == "OK"


def test_lifecycle_inactive_publishes_nothing_and_diagnostics_say_why(node):
    n, out = node
    feed_step(n, 0, -0.1)
    assert len(out["status"]) == 1
    n.trigger_deactivate()
    assert n.state_label == "inactive"
    feed_step(n, 1, -0.1)
    assert len(out["status"]) == 1          # nothing commanded while inactive
    d = dict(n.diagnostics())
    assert d["controller"].level_name == "WARN" and "not commanding" in d["controller"].message
    n.trigger_activate()
    feed_step(n, 2, -0.1)
    assert [s.step for s in out["status"]] == [0, 2]
    # no model for any group yet: the designed warm-up (droop in every step) is OK and says so
    d = dict(n.diagnostics())
    assert d["controller"].level_name == "OK" and d["controller"].message.startswith("warm-up: no model yet")
    assert d["group_1"].level_name == "OK" and d["group_1"].message.startswith("warm-up")
    # still none after model_warmup_s (300 s of sim time from the first step): someone must act
    feed_step(n, 3100, -0.1)
    d = dict(n.diagnostics())
    assert d["controller"].level_name == "ERROR" and "no model" in d["controller"].message
    assert d["group_1"].level_name == "ERROR" and "is the identification node running" in d["group_1"].message
    n.trigger_deactivate()
    n.trigger_cleanup()
    assert n.state_label == "unconfigured" and not n.pubs


def test_invalid_lifecycle_transition_is_refused_not_fatal(node):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    n, _ = node
    req = ChangeState.Request()
    req.transition.id = Transition.TRANSITION_CONFIGURE   # already active: not available
    change_state = next(s for s in n.services if s.srv_type is ChangeState).callback  # the service, as a client reaches it
    resp = change_state(req, ChangeState.Response())
    assert not resp.success and n.state_label == "active"
    req.transition.id = Transition.TRANSITION_DEACTIVATE
    assert change_state(req, ChangeState.Response()).success
    assert n.state_label == "inactive"


def test_model_age_and_frequency_silence_in_diagnostics(node, group_models):
    from rclpy.parameter import Parameter
    from wfc_ros.core.identification import GroupIdentifier, IDENT_PARAMS
    from wfc_ros.core.params import spec, validate
    n, out = node
    ident = GroupIdentifier(validate({}, spec(IDENT_PARAMS), "t"))
    for g in (1, 2, 3):
        n.on_model(g, model_msg(g, group_models[g][0], ident, 0))
    assert n.set_parameters([Parameter("model_max_age_s", value=0.15)])[0].successful
    feed_step(n, 1, -0.1)
    d = dict(n.diagnostics())
    assert d["group_1"].level_name == "OK"      # 0.1 s old
    feed_step(n, 2, -0.1)
    d = dict(n.diagnostics())
    assert d["group_1"].level_name == "WARN" and "old" in d["group_1"].message
    assert d["controller"].level_name == "OK"
    n.last_tick_wall -= 5.0                       # no frequency sample for 5 s
    n.watch_frequency()
    d = dict(n.diagnostics())
    assert d["frequency input"].level_name == "STALE"
    assert n.frequency_silent
    feed_step(n, 3, -0.1)                        # samples resume: served, silence cleared
    assert out["status"][-1].step == 3 and not n.frequency_silent


def test_thread_priority_zero_and_refused_leave_normal_scheduling(monkeypatch):
    import os
    from wfc_ros.ros.node_util import set_thread_priority
    calls = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda *a: calls.append(a))
    assert set_thread_priority(0) == (False, "SCHED_OTHER (thread_priority 0)") and not calls

    def refuse(*a):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    applied, how = set_thread_priority(50)
    assert not applied and how.startswith("SCHED_OTHER") and "CAP_SYS_NICE" in how


def _mpc_node_command(prefix=(), args=()):
    return [*prefix, sys.executable, "-m", "wfc_ros.ros.mpc_node", "--ros-args", *args]


def _can_use_sched_fifo() -> bool:
    import os
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(1))
    except (PermissionError, AttributeError):
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


@pytest.mark.graph
def test_mpc_node_process_runs_every_thread_under_sched_fifo(tmp_path):
    """The executable applies thread_priority (default 50) to all its threads."""
    import os
    from conftest import wait_for
    from wfc_ros.tools.graph import Children
    if not _can_use_sched_fifo():
        pytest.skip("this process may not use SCHED_FIFO (no CAP_SYS_NICE or rtprio limit)")
    logs = tmp_path / "logs"
    with Children(logs) as ch:
        proc = ch.start("mpc", _mpc_node_command())
        wait_for(lambda: "scheduling: SCHED_FIFO 50" in (logs / "mpc.log").read_text(), 60, "the node's scheduling line")
        tids = [int(t) for t in os.listdir(f"/proc/{proc.pid}/task")]
        assert len(tids) > 5  # the executor's and the middleware's threads
        for tid in tids:
            assert os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO
            assert os.sched_getparam(tid).sched_priority == 50
        assert ch.stop(timeout_s=20) == [] and proc.returncode == 0


@pytest.mark.graph
def test_mpc_node_process_at_thread_priority_zero_stays_at_normal_scheduling(tmp_path):
    import os
    from conftest import wait_for
    from wfc_ros.tools.graph import Children
    logs = tmp_path / "logs"
    with Children(logs) as ch:
        proc = ch.start("zero", _mpc_node_command(args=("-p", "thread_priority:=0")))
        wait_for(lambda: "unconfigured: waiting" in (logs / "zero.log").read_text(), 60, "the node to start")
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER
        assert ch.stop(timeout_s=20) == [] and proc.returncode == 0


@pytest.mark.graph
def test_mpc_node_process_without_the_permission_warns_and_runs(tmp_path):
    """CAP_SYS_NICE dropped: a warning naming what is needed, normal scheduling, still running."""
    import os
    import shutil
    from conftest import wait_for
    from wfc_ros.tools.graph import Children
    if os.geteuid() != 0 or not shutil.which("setpriv"):
        pytest.skip("dropping CAP_SYS_NICE needs root and setpriv")
    logs = tmp_path / "logs"
    with Children(logs) as ch:
        proc = ch.start("refused", _mpc_node_command(prefix=("setpriv", "--bounding-set=-sys_nice",
                                                             "--inh-caps=-sys_nice")))
        refused = logs / "refused.log"
        wait_for(lambda: "thread_priority 50:" in refused.read_text(), 60, "the refusal warning")
        text = refused.read_text()
        assert "thread_priority 50: SCHED_OTHER: SCHED_FIFO 50 refused" in text and "CAP_SYS_NICE" in text
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER and proc.poll() is None
        assert ch.stop(timeout_s=20) == [] and proc.returncode == 0
