"""What the nodes take from other DDS writers (issue 16): the rules, without DDS."""
import numpy as np
import pytest

from sim_nodes.ticks import IGNORE, JOIN, NEXT, RESYNC, TAKE, EndWait, TickGate, group_state_problem
from wfc_ros.core.controller import CONTROLLER_PARAMS, FarmController, GroupState, model_problem
from wfc_ros.core.sdmd import SdmdModel

F0 = 50.0


def tick(gate, k, k_now, have=False, df=-0.1, f=None):
    return gate.decide(k, k_now, have, F0 + df if f is None else f, F0, df)


def test_the_tick_gate_takes_the_grid_in_sequence_and_ignores_garbage():
    g = TickGate()
    assert tick(g, 7, None)[0] == JOIN                     # a (re)started group joins
    assert tick(g, 7, 7)[0] == TAKE
    assert tick(g, 7, 7, have=True) == (IGNORE, "old or duplicated step")   # the first one counts
    assert tick(g, 6, 7)[0] == IGNORE                      # out of order
    assert tick(g, 8, 7, have=True)[0] == NEXT             # the grid moved on before the command
    assert tick(g, 7, 7, df=float("nan"))[1] == "non-finite frequency"
    assert tick(g, 7, 7, df=25.0)[0] == IGNORE             # beyond max_abs_delta_f_hz
    assert tick(g, 7, 7, df=-0.1, f=F0 + 0.4)[1].startswith("frequency_hz - f_ref_hz disagrees")
    # one sample from the future does not move the clock; the grid's next one clears it
    assert tick(g, 12, 7)[0] == IGNORE and g.held_jump == 12
    assert tick(g, 8, 7, have=True)[0] == NEXT and g.held_jump is None
    # a jump confirmed by its successor is taken (ticks lost on the way)
    assert tick(g, 20, 8)[0] == IGNORE
    assert tick(g, 21, 8)[0] == RESYNC
    assert sum(g.ignored.values()) == 7 and g.last_reason


def test_the_grid_ignores_states_it_must_not_integrate():
    ok = dict(p_e_pu=[0.5, 0.6], p_e_mean_pu=[0.5, 0.6])
    assert group_state_problem(1, 1, stamp_ns=10, held_stamp_ns=5, **ok) == ""
    assert "non-finite" in group_state_problem(1, 1, [np.nan, 0.6], [0.5, 0.6], 10, 5)
    assert "non-finite" in group_state_problem(1, 1, [0.5, 0.6], [np.inf, 0.6], 10, 5)
    assert "group_id 2" in group_state_problem(1, 2, stamp_ns=10, held_stamp_ns=5, **ok)
    assert "older" in group_state_problem(1, 1, stamp_ns=4, held_stamp_ns=5, **ok)


def _model(scale=1.0, dt_s=0.1):
    A = np.diag([0.99, 0.95, 0.9, 0.8, 0.5]) * scale
    B = np.zeros((5, 2))
    B[0, 0] = -0.01
    return SdmdModel(A, B, dt_s=dt_s)


def _ctrl():
    values = {k: p.default for k, p in CONTROLLER_PARAMS.items()}
    values["group_ids"] = [1]
    return FarmController(values)


def test_a_bad_model_never_reaches_the_qp_and_says_why():
    assert model_problem([_model()], 0.1, 1.05) == ""
    assert model_problem([_model(1.5)], 0.1, 1.05).startswith("unstable A: spectral radius 1.485")
    assert "step 0.2 s" in model_problem([_model(dt_s=0.2)], 0.1, 1.05)
    c = _ctrl()
    assert c.add_model(1, _model()) == ""
    good = c.models[1]
    why = c.add_model(1, _model(1.5), 5.0)
    assert why.startswith("unstable A") and c.models[1] is good      # the previous model is kept
    assert c.rejected_models[1].total == 1 and c.rejected_models[1].last_reason == why


def test_each_model_reaches_the_qp_at_its_own_step_when_a_newer_one_came_before_it():
    """Two models of one group, the newer arriving before the older's step (the identifier ran
    ahead of the loop): the older is in the QP from its step, the newer from its own, as
    in-process, where each arrives at its stamp (issue 31: through DDS the newer one came
    later and the older was used a second earlier than in-process)."""
    c = _ctrl()
    s = GroupState(np.array([1.0]), np.array([9.0]), np.array([0.6]), np.array([0.6]), 1.5, 0.1, 1.12, 0.7, 1.3)
    older, newer = _model(), _model(0.99)
    delay_k = round(c.v["model_apply_delay_s"] / c.v["dt_s"])
    in_qp = {}
    for k in range(0, 10 + 2 * delay_k):
        if k == 5:
            assert c.add_model(1, older, 1.0) == "" and c.add_model(1, newer, 1.5) == ""
        c.add_state(1, k, s)
        c.add_tick(k, -0.05, None)
        (step,) = c.take_steps()
        in_qp[k] = c.models.get(1, [None])[0]
    k_old, k_new = round(1.0 / 0.1) + delay_k, round(1.5 / 0.1) + delay_k
    assert all(in_qp[k] is None for k in range(k_old))
    assert all(in_qp[k] is older for k in range(k_old, k_new))
    assert all(in_qp[k] is newer for k in range(k_new, 10 + 2 * delay_k))
    assert c.model_stamp_s[1] == 1.5 and not c.pending


def test_in_lock_step_a_step_waits_for_the_identifiers_models_due_by_then():
    """wait_for_identification: step k is held until the identifier has processed the states
    up to k - 1 - delay and its models of them are in; given up after identification_wait_s
    (release), resumed by the next progress."""
    c = _ctrl()
    c.v["wait_for_identification"] = True
    s = GroupState(np.array([1.0]), np.array([9.0]), np.array([0.6]), np.array([0.6]), 1.5, 0.1, 1.12, 0.7, 1.3)
    delay_k = round(c.v["model_apply_delay_s"] / c.v["dt_s"])
    ns = round(c.v["dt_s"] * 1e9)

    def offer(k):
        c.add_state(1, k, s)
        c.add_tick(k, -0.05, None)
        return [st.k for st in c.take_steps()]

    assert [offer(k) for k in range(delay_k + 1)] == [[k] for k in range(delay_k + 1)]   # nothing due yet
    k = delay_k + 1
    assert offer(k) == [] and c.held_k == k                          # no word from the identifier
    c.add_ident_progress(0, {1: 0})                                  # up to step 0, a model of it published
    assert list(c.take_steps()) == [] and c.held_k == k              # ... not yet received
    c.model_arrived(1, 0)
    assert c.add_model(1, _model(), 0.0) == ""
    (step,) = c.take_steps()
    assert step.k == k and c.held_k is None
    assert 1 in c.models and not step.result.fallback               # due at step delay_k: in the QP for k
    assert offer(k + 1) == [] and c.held_k == k + 1                  # progress 0 covers step k only
    c.release_ident_wait()
    assert [st.k for st in c.take_steps()] == [k + 1] and c.ident_waits_timed_out == 1
    assert offer(k + 2) == [k + 2]                                   # released until the next progress
    c.add_ident_progress(2 * ns, {1: 0})
    assert offer(k + 3) == [] and c.held_k == k + 3
    c.add_ident_progress(3 * ns, {1: 0})
    assert [st.k for st in c.take_steps()] == [k + 3]


def test_a_state_with_nan_is_refused_and_counted():
    c = _ctrl()
    s = GroupState(np.array([1.0]), np.array([9.0]), np.array([0.6]), np.array([0.6]), 1.5, 0.1, 1.12, 0.7, 1.3)
    bad = GroupState(np.array([np.nan]), np.array([-np.inf]), np.array([0.6]), np.array([0.6]), 1.5, 0.1, 1.12, 0.7, 1.3)
    assert c.add_state(1, 3, s) == ""
    assert c.add_state(1, 3, bad) == "non-finite values"
    assert c.states[1][3] is s and c.rejected_states[1].total == 1
    st = dict(c.statuses(True, "active", 0.1, 1.0, 300.0))["group_1"]
    assert st.level_name == "WARN" and "rejected" in st.message


@pytest.mark.parametrize("n", [0, 2])
def test_ragged_states_are_refused(n):
    c = _ctrl()
    s = GroupState(np.ones(n), np.ones(1), np.ones(1), np.ones(1), 1.5, 0.1, 1.12, 0.7, 1.3)
    assert c.add_state(1, 0, s) == "empty or ragged arrays"


def test_a_frequency_sample_from_the_future_is_not_the_plants():
    from wfc_ros.core.controller import check_tick
    assert check_tick(49.9, 50.0, -0.1, 8, 6, {}, 5.0, newest_state_k=7) == ""      # the grid's next
    assert "ahead of the newest group state" in check_tick(49.1, 50.0, -0.9, 12, 6, {}, 5.0, newest_state_k=7)


def test_a_held_up_controller_commands_the_newest_step_only():
    """Ticks and states of steps 3..6 all in at once (the node was stopped): only step 6 is
    solved; 3..5 are counted as skipped (their groups have taken them already)."""
    c = _ctrl()
    c.add_model(1, _model())
    s = GroupState(np.array([1.0]), np.array([9.0]), np.array([0.6]), np.array([0.6]), 1.5, 0.1, 1.12, 0.7, 1.3)
    for k in range(3, 7):
        c.add_state(1, k, s)
        c.add_tick(k, -0.05, None)
    assert [st.k for st in c.take_steps()] == [6] and c.skipped_steps.total == 3


def test_the_dds_profile_is_set_unless_one_is_given():
    import xml.etree.ElementTree as ET
    from wfc_ros.ros.dds_env import use_dds_profile
    env = {}
    f = use_dds_profile(env)
    assert f and env["FASTRTPS_DEFAULT_PROFILES_FILE"] == f
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    hb = ET.parse(f).getroot().find(".//d:data_writer/d:times/d:heartbeatPeriod", ns)
    assert hb.find("d:sec", ns).text == "0" and hb.find("d:nanosec", ns).text == "100000000"
    mine = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    assert use_dds_profile(mine) is None and mine == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}


def test_fast_dds_errors_go_to_stderr_and_leave_a_commands_stdout_alone(tmp_path):
    """The profile sends Fast DDS's own log to stderr: a copy with a bad element makes the
    parser complain, and stdout still carries only what the process printed."""
    import os
    import subprocess
    import sys
    from wfc_ros.ros.dds_env import use_dds_profile
    env = {}
    text = open(use_dds_profile(env)).read()
    bad = tmp_path / "bad.xml"
    bad.write_text(text.replace("<heartbeatPeriod>", "<bogusElement>1</bogusElement><heartbeatPeriod>", 1))
    code = ("import rclpy; from std_msgs.msg import String; rclpy.init(); n = rclpy.create_node('probe'); "
            "n.create_publisher(String, '/probe', 1); print('ANSWER'); n.destroy_node(); rclpy.shutdown()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(bad)})
    assert r.returncode == 0, r.stderr
    assert r.stdout == "ANSWER\n" and "XMLPARSER" in r.stderr and "bogusElement" in r.stderr


def test_a_second_p_ref_writer_counts_when_it_speaks_or_outlasts_a_lease():
    from sim_nodes.ticks import WriterCount
    w = WriterCount(periods=3)
    assert w.update(2, {"mpc", "fault"}) == 2                        # two sources: at once
    w = WriterCount(periods=3)
    assert [w.update(2, {"mpc"}) for _ in range(4)] == [1, 1, 2, 2]   # a silent second publisher: after 3 periods
    assert w.update(1, {"mpc"}) == 1 and w.run == 0                 # a killed writer's ghost gone


def test_the_grid_ends_once_its_readers_caught_up_or_at_its_bound():
    w = EndWait(finished=100.0, max_s=10.0, linger_s=0.5)
    assert w.decide(100.1, True) == "wait"           # caught up: still up linger_s
    assert w.decide(100.7, True) == "done"
    # a killed reader is unacknowledged until its lease ends, then its successor matches late
    w = EndWait(finished=100.0, max_s=10.0, linger_s=0.5)
    assert [w.decide(t, ok) for t, ok in ((100.4, True), (101.0, False), (104.0, False), (105.0, True),
                                          (105.4, True), (105.6, True))] == ["wait"] * 5 + ["done"]
    # readers never caught up: the run ends at the bound (and the node says so)
    w = EndWait(finished=100.0, max_s=10.0, linger_s=0.5)
    assert w.decide(109.9, False) == "wait" and w.decide(110.1, False) == "timeout"


def test_one_units_unfit_model_leaves_the_groups_other_units_in_the_qp():
    """A group modelled per unit: a refused unit model puts that unit (not the group) on its
    droop share, or keeps the unit's previous model; all refused is the group's refusal."""
    c = _ctrl()
    s = GroupState(np.ones(3), np.full(3, 9.0), np.full(3, 0.6), np.full(3, 0.6), 1.5, 0.1, 1.12, 0.7, 1.3)
    assert c.add_model(1, [_model(), _model(1.5), _model()]) == ""
    assert c.rejected_models[1].total == 1 and "unit 1 unstable A" in c.rejected_models[1].last_reason
    c.add_state(1, 0, s)
    assert [m is None for m in c.mpc.models] == [False, True, False]
    c.add_tick(0, -0.1, None)
    (step,) = c.take_steps()
    assert not step.result.fallback and step.result.unmodelled == (1,) and step.droop_share_groups == [1]
    # the unmodelled unit's droop share: K_df |df| in its own pu, on top of its P_MPPT
    assert step.p_ref_pu[1][1] == pytest.approx(0.6 + c.v["kdf_pu_per_hz"] * 0.1, abs=1e-6)
    # unit 0's new model refused: it keeps the one it has; unit 1 now has one
    first = c.mpc.models[0]
    assert c.add_model(1, [_model(1.5), _model(0.99), _model()], 0.0) == ""
    for k in range(1, round(c.v["model_apply_delay_s"] / c.v["dt_s"]) + 3):   # until it is in the QP
        c.add_state(1, k, s)
        c.add_tick(k, -0.1, None)
        list(c.take_steps())
    assert c.mpc.models[0] is first and c.mpc.models[1] is not None
    why = c.add_model(1, [_model(1.5)] * 3, 0.1)
    assert why.startswith("all 3 unit models refused") and c.rejected_models[1].total == 3


def test_a_unit_model_beyond_its_inertia_is_refused_alone_once_the_inertia_is_known():
    """Per-unit models taken before any state (the inertia unknown) are checked again when the
    QP is built: only the unit whose response is beyond its inertia goes to its droop share."""
    c = _ctrl()
    fast = _model()
    fast.B[0, 0] = -0.5          # 0.5 pu/pu after one step: beyond e t / (2 H omega_min) at H 4 s
    assert c.add_model(1, [_model(), fast, _model()]) == ""          # no inertia yet: taken
    s = GroupState(np.ones(3), np.full(3, 9.0), np.full(3, 0.6), np.full(3, 0.6), 1.5, 0.1, 1.12, 0.7, 1.3,
                   inertia_s=4.0)
    c.add_state(1, 0, s)
    assert [m is None for m in c.mpc.models] == [False, True, False]
    assert "unit 1 unfit for control: response -0.5 pu/pu" in c.rejected_models[1].last_reason
