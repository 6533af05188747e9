"""Online identification: the core without DDS, then the node in a ROS graph."""
import math

import numpy as np
import pytest

from wfc_ros.core import models

from wfc_ros.core.identification import IDENT_PARAMS, FarmIdentifier, GroupIdentifier
from wfc_ros.core.params import validate, spec
from wfc_ros.tools.table1 import draw_scenarios, simulate

SCHEMA = spec(IDENT_PARAMS)


def values(**kw):
    """The identifier's values; these tests are of the paper's SDMD unless they say method arx."""
    return validate({"method": "paper", **kw}, SCHEMA, "test")


@pytest.fixture(scope="module")
def plant():
    sc = draw_scenarios(1, seed=4, steps=3000)
    w, p = simulate(sc)
    return w[:, 0], p[:, 0], sc.v_mps[:, 0]


def before(p, k):
    """The order a group reports at sample k: the one applied over [t_k-1, t_k]."""
    return p[max(k - 1, 0)]


def feed(ident, w, p, v, k0=0, t0=0.0):
    published = []
    for k in range(len(w)):
        t = t0 + (k0 + k) * 0.1
        ident.add(t, w[k], before(p, k), v[k])
        m, reason = ident.update(t)
        if m is not None:
            published.append((t, m))
    return published


def test_nothing_before_enough_good_data_then_a_model(plant):
    w, p, v = plant
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=5.0))
    pub = feed(ident, w[:1100], p[:1100], v[:1100])
    assert pub == [] and "waiting for data" in ident.last_reason
    pub = feed(ident, w[1100:], p[1100:], v[1100:], k0=1100)
    assert pub and pub[0][0] >= 119.9
    m = pub[-1][1]
    assert m.alpha > 0 and m.n_samples > 1000
    # every published model predicts the plant's next 10 s sensibly
    k0 = 2800
    pred = m.predict(w[k0], v[k0], np.column_stack([p[k0:k0 + 100], v[k0:k0 + 100]]))
    assert np.sqrt(np.sum((pred - w[k0 + 1:k0 + 101]) ** 2)) < 0.5


def test_the_live_skill_is_the_published_models_score_against_holding_omega(plant):
    """At publication: the model's recent score and holding omega's, on the same samples."""
    from wfc_ros.core.models import holdout_score, persistence_score
    w, p, v = plant
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=5.0))
    assert ident.model_skill is None
    for k in range(len(w)):
        ident.add(k * 0.1, w[k], before(p, k), v[k])
        m, _ = ident.update(k * 0.1)
        if m is not None:
            break
    n = min(ident.values["test_samples"], len(ident.buf))
    rw, rp, rv = (np.array([s[i] for s in list(ident.buf)[-n:]]) for i in (1, 2, 3))
    assert ident.model_score == pytest.approx(holdout_score(m, rw, rp, rv))
    assert ident.model_skill == pytest.approx(1 - ident.model_score / persistence_score(rw))


def test_persistence_score_is_holding_the_last_omega():
    from wfc_ros.core.models import persistence_score
    w = np.arange(300) * 0.001                     # a ramp: holding omega is off by 0.001 k
    expected = np.sqrt(np.sum((0.001 * np.arange(1, 101)) ** 2))
    assert persistence_score(w) == pytest.approx(expected)
    with pytest.raises(ValueError, match="more than 100 samples"):
        persistence_score(w[:90])


def test_bad_samples_are_counted_and_never_enter_the_window(plant):
    w, p, v = plant
    ident = GroupIdentifier(values())
    feed(ident, w[:50], p[:50], v[:50])
    n = len(ident.buf)
    assert ident.add(5.1, math.nan, 0.5, 9.0) and ident.add(5.1, 1.0, math.inf, 9.0)
    assert ident.add(5.1, 1.0, 0.5, 0.0) and ident.add(5.1, 1.0, 0.5, -2.0)   # wind <= 0 (1/v)
    assert ident.add(5.1, 7.0, 0.5, 9.0)                                         # out of range
    assert ident.add(4.9, 1.0, 0.5, 9.0) and ident.add(4.9, 1.0, 0.5, 9.0)       # stamps back / duplicated
    c = ident.counts
    assert (c.rejected_nonfinite, c.rejected_wind, c.rejected_range, c.rejected_stamp) == (2, 2, 1, 2)
    assert len(ident.buf) == n
    assert ident.add(9.0, 1.0, 0.5, 9.0) is None and c.gaps == 1                # a gap splits


def test_ill_conditioned_window_keeps_the_previous_model(plant):
    w, p, v = plant
    ident = GroupIdentifier(values(window_samples=1500, min_samples=1200, update_period_s=1.0))
    pub = feed(ident, w[:1500], p[:1500], v[:1500])
    assert pub
    before = ident.model
    n = 1600  # then the turbine sits still: constant wind and P_ref, no excitation at all
    for k in range(n):
        t = 150.0 + k * 0.1
        ident.add(t, 1.0, 0.5, 9.0)
        m, reason = ident.update(t)
        assert m is None or k < 1500
    assert before is not None and ident.model is not None
    assert ident.counts.models_kept > 0
    assert "ill-conditioned" in ident.last_reason and "previous model kept" in ident.last_reason


@pytest.mark.slow
def test_a_worse_candidate_is_not_published(plant, monkeypatch):
    w, p, v = plant
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=1.0))
    feed(ident, w[:1300], p[:1300], v[:1300])
    good = ident.model
    assert good is not None
    real = ident.rec.model

    def spoiled():
        m = real()
        m.B = m.B * 1.05  # same conditioning, stable, but predicts worse
        return m
    monkeypatch.setattr(ident.rec, "model", spoiled)
    t = 130.0
    ident.add(t, w[1300], before(p, 1300), v[1300])
    m, reason = ident.update(t + 1.0)
    assert m is None and "no better" in reason and ident.model is good


@pytest.mark.graph
def test_identification_node_publishes_transient_local_models(tmp_path, paper_case):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from msg_schemas.msg import KoopmanModel
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.graph import NODE_MODULES, Children, collect_run, node_command
    from wfc_ros.ros.convert import model_from_msg
    from wfc_ros.ros.node_util import QOS_MODEL
    from wfc_ros.ros.params_file import write_params_file

    pf = tmp_path / "ident.yaml"
    write_params_file(pf, {"identification": {"group_ids": [1, 2, 3], "update_period_s": 5.0}})
    sc = load_scenario(paper_case, {"duration_s": 200.0, "control_mode": "droop"})
    with Children(tmp_path / "logs") as ch:
        ch.start("identification", node_command(NODE_MODULES["identification"], str(pf), "identification"))
        log = collect_run(sc, tmp_path / "run", timeout_s=120, also_running=("identification",))
        assert len(log.t_s) == 2001
        # a late joiner gets each group's latest model at once (transient local)
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = Node("late_mpc", context=ctx)
            got = {}
            for g in (1, 2, 3):
                node.create_subscription(KoopmanModel, f"/farm/group_{g}/model",
                                         lambda m: got.__setitem__(m.group_id, m), QOS_MODEL)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            end = __import__("time").monotonic() + 20
            while len(got) < 3 and __import__("time").monotonic() < end:
                ex.spin_once(timeout_sec=0.1)
        finally:
            rclpy.shutdown(context=ctx)
        assert ch.dead() == []
    assert sorted(got) == [1, 2, 3]
    for g, msg in got.items():
        m = model_from_msg(msg)
        assert msg.method == "arx" == m.method and msg.delays == m.lags > 0   # the node's default
        assert models.unfit_for_control(m) == ""
        # nothing lost, no gap; the initial state is re-announced until subscribers connect,
        # and those exact repeats are ignored (not refused as non-increasing stamps)
        k = round(msg.header.stamp.sec / 0.1 + msg.header.stamp.nanosec * 1e-8)
        assert k >= 450 and msg.window_samples <= k and msg.gaps == 0 and msg.samples_rejected == 0
        assert msg.recent_rmse_pu < 1.0


@pytest.mark.slow
def test_model_message_carries_the_fit_method():
    from wfc_ros.core.sdmd import fit
    from wfc_ros.ros.convert import model_from_msg, model_msg
    sc = draw_scenarios(1, seed=4, steps=3000)
    w, p = simulate(sc)
    m = fit(w[:, 0], p[:, 0], sc.v_mps[:, 0], "paper", 0.02, method="multistep")
    msg = model_msg(2, m, GroupIdentifier(values()), 0)
    assert msg.method == "multistep"
    back = model_from_msg(msg)
    assert back.method == "multistep" and np.array_equal(back.A, m.A)
    msg.method = ""  # a publisher from before the field: eq. (20)
    assert model_from_msg(msg).method == "paper"


def test_the_arx_method_publishes_arx_models_under_the_same_residual_test(plant):
    """method arx: the candidate is the ARX on delays (state-space form), its window and delays
    chosen every arx_reselect_s and solved from its recursive sums between, scored like an SDMD
    candidate on the recent samples; it predicts the plant's next 10 s. A gap in the stream
    restarts its contiguous window."""
    from wfc_ros.core.arx import ArxModel
    from wfc_ros.core.models import holdout_score, persistence_score
    w, p, v = plant
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=5.0, method="arx"))
    first = None
    for k in range(2500):
        ident.add(k * 0.1, w[k], before(p, k), v[k])
        m, _ = ident.update(k * 0.1)
        if m is not None and first is None:   # at publication: its recent score and holding omega's
            first, first_select = m, k * 0.1
            n = ident.values["test_samples"]
            rw, rp, rv = (np.array([s[i] for s in list(ident.buf)[-n:]]) for i in (1, 2, 3))
            assert ident.model_score == pytest.approx(holdout_score(m, rw, rp, rv))
            assert ident.model_skill == pytest.approx(1 - ident.model_score / persistence_score(rw))
    m = ident.model
    assert isinstance(first, ArxModel) and isinstance(m, ArxModel) and ident.model_skill > 0
    assert m.lags in (5, 10, 20) and m.step_response_10s < 0
    k0 = 2800
    pred = m.predict(w[k0 - m.lags + 1:k0 + 1], np.column_stack([p[k0 - m.lags + 1:k0], v[k0 - m.lags + 1:k0]]),
                         np.column_stack([p[k0:k0 + 100], v[k0:k0 + 100]]))
    assert np.sqrt(np.sum((pred - w[k0 + 1:k0 + 101]) ** 2)) < 0.5
    # between selections the candidate is solved from the recursive sums of the chosen window,
    # which slide with the samples: the batch fit of the latest window
    from wfc_ros.core.arx import fit_arx
    rec = ident.arx_rec
    L, W = rec.lags, rec.window + rec.lags
    assert rec.n_pairs == rec.window                          # chosen again every 60 s since the first
    assert first_select + 60.0 <= ident.next_select_t <= 249.9 + 60.0
    # (samples 0-2499 fed: the rows end at 2498, whose order came with sample 2499)
    np.testing.assert_allclose(rec.model().step_response(100),
                               fit_arx(w[2499 - W:2499], p[2499 - W:2499], v[2499 - W:2499], L).step_response(100),
                               rtol=1e-6, atol=1e-9)
    # a gap: at the next selection the window since it is too short, the model is kept and says why
    ident.add(260.0, w[2500], before(p, 2500), v[2500])
    ident.add(260.1, w[2501], before(p, 2501), v[2501])     # its row: the first after the gap
    ident.next_update_t = ident.next_select_t = -math.inf
    assert ident.update(260.0)[0] is None and "since the last gap" in ident.last_reason


def test_the_arx_method_fits_the_current_pitch_regime_and_chooses_again_when_it_changes():
    """With the pitch in the samples, the identifier's ARX is of the latest sample's pitch regime;
    the first update after the pitch loop switches on chooses again (without waiting for
    arx_reselect_s), from the window's earlier rows of that regime. A non-finite pitch (not
    measured) leaves the window without a regime."""
    rng = np.random.default_rng(7)
    n = 4000
    pitch = np.where((np.arange(n) // 500) % 2 == 1, 5.0, 0.0)   # 500 samples off, 500 on, ...
    p = 0.6 + 0.05 * rng.standard_normal(n)
    v = 9.0 + rng.standard_normal(n)
    w = np.full(n, 1.1)
    for k in range(n - 1):
        w[k + 1] = (0.9 * w[k] + 0.12 - 0.002 * (p[k] - 0.6)) if pitch[k] > 0.1 else w[k] - 0.01 * (p[k] - 0.6)
    w += 1e-5 * rng.standard_normal(n)
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=1.0, method="arx", arx_reselect_s=600.0))
    for k in range(2499):                       # ends 499 samples into an off block
        ident.add(k * 0.1, w[k], before(p, k), v[k], pitch[k])
        ident.update(k * 0.1)
    assert ident.arx_rec.regime == "pitch_off"
    chosen_until = ident.next_select_t
    for k in range(2499, 2900):                 # the pitch loop switches on at 2500
        ident.add(k * 0.1, w[k], before(p, k), v[k], pitch[k])
        ident.update(k * 0.1)
        if k == 2510:   # chosen again at the first update after the switch's row (sample 2500's, in with
            # sample 2501), on the on-blocks the window still holds
            assert 250.0 + 600.0 < ident.next_select_t <= 251.0 + 600.0 + 1e-9 and ident.arx_rec.regime == "pitch_on"
    assert chosen_until < 2500 * 0.1 + 600.0
    assert ident.arx_rec.model().step_response(100)[-1] == pytest.approx(-0.002 * (1 - 0.9 ** 100) / 0.1, rel=0.05)
    ident.add(290.0, w[2900], before(p, 2900), v[2900], float("nan"))
    ident.add(290.1, w[2901], before(p, 2901), v[2901], float("nan"))   # the NaN sample's row in
    ident.next_update_t = ident.next_select_t = -math.inf
    ident.update(290.0)
    assert ident.arx_rec.regime == ""


def test_an_arx_model_message_round_trips_and_a_malformed_one_is_refused(plant):
    from wfc_ros.core.arx import ArxModel, fit_arx
    from wfc_ros.ros.convert import model_from_msg, model_msg
    w, p, v = plant
    ss = fit_arx(w, p, v, 5)
    msg = model_msg(3, ss, GroupIdentifier(values()), 0)
    assert (msg.method, msg.delays, msg.n_lift, msg.observables) == ("arx", 5, 14, "arx")
    assert msg.observable_exprs[0] == "w[k-1]" and msg.observable_exprs[-1] == "1"
    back = model_from_msg(msg)
    assert isinstance(back, ArxModel) and np.array_equal(back.A, ss.A) and np.array_equal(back.B, ss.B)
    msg.delays = 4
    with pytest.raises(ValueError, match="an ARX with 4 delays has A 11x11"):
        model_from_msg(msg)
    msg.delays = 5
    a = np.array(msg.a_matrix)
    a[20] = 0.5                     # a delay line that does not shift
    msg.a_matrix = a.tolist()
    with pytest.raises(ValueError, match="not the delay-state form"):
        model_from_msg(msg)


def test_a_candidate_no_better_is_kept_quietly_and_counted(plant, monkeypatch):
    """Keeping a good model is normal operation: a candidate that loses the residual test is no
    news (counted, quiet, no log line), by a little (within candidate_tolerance, counted apart)
    or by a lot."""
    import wfc_ros.core.identification as idm
    w, p, v = plant
    farm = FarmIdentifier({**values(min_samples=1200, update_period_s=5.0, candidate_tolerance=0.05),
                           "group_ids": [1], "dt_s": 0.1})
    ident = farm.idents[1]
    feed(ident, w[:1300], p[:1300], v[:1300])
    assert ident.model is not None
    scores = iter([1.01, 1.0, 1.2, 1.0])  # candidate, current; candidate, current
    monkeypatch.setattr(idm, "holdout_score", lambda *a, **k: next(scores))
    t = 1300 * 0.1
    m, reason = ident.update(t + 10.0)
    assert m is None and "previous model kept" in reason and ident.last_quiet
    m, reason = ident.update(t + 20.0)
    assert m is None and ident.last_quiet
    assert ident.counts.models_kept >= 2 and ident.counts.models_kept_close == 1
    monkeypatch.setattr(idm, "holdout_score", lambda m, *a, **k: 1.0 if m is ident.model else 2.0)   # candidates lose
    logs = [farm.add_state(1, int(round((t + 30.0 + 0.1 * i) * 1e9)), [w[1300 + i]], [p[1300 + i]], [v[1300 + i]]).log
            for i in range(100)]
    assert logs == [""] * 100 and ident.counts.models_kept >= 4


def test_an_unfit_candidate_is_refused_counted_and_warned_once(plant, monkeypatch):
    """Whatever the method, a candidate unfit for control never leaves the identifier: the
    model in use stays, the refusal is counted and logged as a warning once per kind of reason."""
    w, p, v = plant
    farm = FarmIdentifier({**values(min_samples=1200, update_period_s=1.0), "group_ids": [1], "dt_s": 0.1})
    ident = farm.idents[1]
    feed(ident, w[:1300], p[:1300], v[:1300])
    good, before_unfit = ident.model, ident.counts.models_unfit
    real = ident.rec.model

    def wrong_sign():
        m = real()
        m.B = -m.B   # more P_ref speeds the rotor up
        return m
    monkeypatch.setattr(ident.rec, "model", wrong_sign)
    ups = [farm.add_state(1, int(round((130.0 + 0.1 * i) * 1e9)), [w[1300 + i]], [p[1300 + i]], [v[1300 + i]])
           for i in range(40)]
    refused = [u for u in ups if "unfit for control" in u.reason]
    assert len(refused) >= 3 and all(u.model is None for u in ups) and ident.model is good
    assert ident.counts.models_unfit - before_unfit == len(refused)
    assert [u.log for u in refused] == ["warning"] + [""] * (len(refused) - 1)   # the numbers vary, the news does not
    assert "does not slow the rotor" in farm.last_reason(1)
    # the unit's inertia, once a state gives it, bounds the gain: a tenfold one is refused
    monkeypatch.setattr(ident.rec, "model", lambda: _scaled(real(), 30.0))
    farm.add_state(1, int(136.0e9), [w[1360]], [p[1360]], [v[1360]], inertia_s=4.3, omega_min_pu=0.7)
    up = farm.add_state(1, int(137.1e9), [w[1361]], [p[1361]], [v[1361]], inertia_s=4.3, omega_min_pu=0.7)
    assert "beyond what the inertia allows" in up.reason and ident.model is good


def _scaled(m, factor):
    m.B = m.B * factor
    return m


def test_the_online_fit_pairs_each_omega_with_the_p_ref_applied_over_the_step_before_it():
    """A known linear plant omega_k+1 = 0.98 omega_k - 0.01 P_k + 0.002 v_k + 0.02, reporting at
    t_k+1 the order P_k it applied over [t_k, t_k+1] (as every turbine group does): the
    identifier pairs omega_k+1 with that P_k, so its model answers a P_ref step at once, with
    the plant's own gain (one step late, the first step's response would be zero)."""
    rng = np.random.default_rng(11)
    n = 1500
    p = 0.6 + 0.05 * rng.standard_normal(n)
    v = 9.0 + 0.5 * rng.standard_normal(n)
    w = np.empty(n + 1)
    w[0] = 1.0
    for k in range(n):
        w[k + 1] = 0.98 * w[k] - 0.01 * p[k] + 0.002 * v[k] + 0.02
    ident = GroupIdentifier(values(min_samples=1200, update_period_s=10.0, method="arx"))
    for k in range(1, n + 1):      # the sample at t_k: omega_k, the order applied before it, the wind
        ident.add(k * 0.1, w[k], p[k - 1], v[min(k, n - 1)])
        ident.update(k * 0.1)
    m = ident.model
    assert m is not None
    want = -0.01 * (1 - 0.98 ** np.arange(1, 101)) / 0.02
    np.testing.assert_allclose(m.step_response(100), want, rtol=1e-6, atol=1e-9)
    assert m.step_response(1)[0] == pytest.approx(-0.01, rel=1e-6)
