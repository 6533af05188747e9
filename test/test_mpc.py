"""FarmMpc core (no DDS): droop equality, bounds, soft rotor-speed limits, saturation, fallbacks."""
import numpy as np
import pytest

from wfc_ros.core.mpc import MPC_PARAMS, FarmMpc, MpcResult, Objective, droop_allocation
from wfc_ros.core.params import spec, validate
from wfc_ros.core.sdmd import SdmdModel, fit
from wfc_ros.tools.table1 import draw_scenarios, simulate

SCHEMA = spec(MPC_PARAMS)


@pytest.fixture(scope="module")
def models():
    sc = draw_scenarios(3, seed=6, steps=3000)
    w, p = simulate(sc)
    out = [fit(w[:, j], p[:, j], sc.v_mps[:, j], "paper", None, rcond=1e-4) for j in range(3)]
    meas = (w[-1], sc.v_mps[-1], p[-1])
    return out, meas


# the QP's answer, not this machine's speed: the wall-clock budget at its upper bound (a loaded
# core can take over the default 50 ms for a first solve); its own test sets it
QP_ONLY = {"time_budget_s": 1.0}


def make(models, n=3, **over):
    v = validate({**QP_ONLY, **over}, SCHEMA, "test")
    mpc = FarmMpc(np.full(n, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, v)
    for i in range(n):
        mpc.set_model(i, models[i % len(models)])
    return mpc


def measurement(meas, n=3):
    w, v, p = (np.resize(a, n) for a in meas)
    from sim_nodes.dfig import p_mppt_pu
    return w, v, p_mppt_pu(w), p


@pytest.mark.parametrize("df", [-0.2, -0.05, 0.0, 0.1])  # |K_df df| <= the 0.045 pu/step rate
def test_droop_equality_is_exact_and_bounds_hold(models, df):
    ms, meas = models
    mpc = make(ms)
    w, v, pm, pp = measurement(meas)
    r = mpc.step(w, v, pm, pp, df, 0.2)
    assert r.fallback == "" and r.status in ("solved", "solved inaccurate") and not r.saturated
    assert abs(r.tracking_error_pu) < 1e-9
    assert np.all(r.p_ref_pu >= 0.1 - 1e-12) and np.all(r.p_ref_pu <= 1.12 + 1e-12)
    assert np.all(np.abs(r.p_ref_pu - pp) <= 0.045 + 1e-12)  # rate limit from the last P_ref
    assert r.predicted_omega_pu.shape == (3, 100)


def test_requirement_beyond_the_bounds_is_saturated_and_reported(models):
    ms, meas = models
    mpc = make(ms)
    w, v, pm, pp = measurement(meas)
    r = mpc.step(w, v, pm, pp, -5.0, 1.0)  # asks +5 pu: impossible within bounds and rate limits
    assert r.saturated and r.fallback == ""
    assert np.allclose(r.p_ref_pu, np.minimum(1.12, pp + 0.045))  # everyone at its limit
    assert r.tracking_error_pu < -0.1  # the shortfall is reported, in farm pu
    assert np.all(np.isfinite(r.p_ref_pu))
    # the rate limit alone: +0.06 pu asked, at most 0.045 per step: saturated at step 0 only
    r = mpc.step(w, v, pm, pm, -0.3, 0.2)
    assert r.saturated and r.fallback == "" and -0.0151 < r.tracking_error_pu < -0.0149


def test_a_unit_without_a_model_gets_its_droop_share_while_the_others_are_optimised(models):
    ms, meas = models
    v = validate(QP_ONLY, SCHEMA, "test")
    mpc = FarmMpc(np.full(3, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, v)
    w, vv, pm, pp = measurement(meas)
    r = mpc.step(w, vv, pm, pp, -0.2, 0.2)
    assert "no model for unit(s) [0, 1, 2]" in r.fallback   # no model at all: the droop allocation
    np.testing.assert_allclose(r.p_ref_pu, droop_allocation(pm, -0.2, 0.2, 0.1, 1.12))
    mpc.set_model(0, ms[0])
    r = mpc.step(w, vv, pm, pp, -0.2, 0.2)
    assert r.fallback == "" and r.status == "solved" and r.unmodelled == (1, 2)
    share = np.clip(droop_allocation(pm, -0.2, 0.2, 0.1, 1.12), pp - 0.045, pp + 0.045)
    np.testing.assert_allclose(r.p_ref_pu[1:], share[1:], atol=1e-9)
    assert abs(r.tracking_error_pu) < 1e-12   # unit 0 takes whatever the others' shares leave
    mpc.set_model(1, ms[1])
    mpc.set_model(2, ms[2])
    assert mpc.step(w, vv, pm, pp, -0.2, 0.2).unmodelled == ()
    mpc.clear_model([2])
    assert mpc.step(w, vv, pm, pp, -0.2, 0.2).unmodelled == (2,)


def test_bad_measurement_falls_back_to_droop(models):
    ms, meas = models
    w, vv, pm, pp = measurement(meas)
    mpc = make(ms)
    w2 = w.copy()
    w2[1] = np.nan
    r = mpc.step(w2, vv, pm, pp, -0.2, 0.2)
    assert "non-finite" in r.fallback and np.all(np.isfinite(r.p_ref_pu))
    vv2 = vv.copy()
    vv2[0] = 0.0
    assert "invalid" in mpc.step(w, vv2, pm, pp, -0.2, 0.2).fallback


def test_solver_over_its_time_budget_falls_back(models):
    ms, meas = models
    mpc = make(ms, time_budget_s=0.001, solver_eps=1e-12, solver_max_iter=1_000_000)
    w, v, pm, pp = measurement(meas)
    r = mpc.step(w, v, pm, pp, -0.2, 0.2)
    assert r.fallback and ("time" in r.fallback or "solver" in r.fallback)
    np.testing.assert_allclose(r.p_ref_pu, droop_allocation(pm, -0.2, 0.2, 0.1, 1.12))


def test_model_change_updates_the_same_solver_in_place(models):
    ms, meas = models
    mpc = make(ms)
    w, v, pm, pp = measurement(meas)
    mpc.step(w, v, pm, pp, -0.1, 0.2)
    solver = mpc._prob
    mpc.set_model(1, ms[2])
    r = mpc.step(w, v, pm, pp, -0.1, 0.2)
    assert mpc._prob is solver and r.fallback == "" and abs(r.tracking_error_pu) < 1e-9


def test_support_goes_where_rotor_speed_moves_least(models):
    """Two units, identical except that unit 1's rotor is 4x less sensitive to P_ref: the
    optimum of (22) gives unit 1 the larger share of the requirement."""
    ms, meas = models
    base = ms[0]
    stiff = SdmdModel(base.A.copy(), base.B.copy(), base.observables, base.alpha)
    stiff.B[:, 0] *= 0.25
    v = validate(QP_ONLY, SCHEMA, "test")
    mpc = FarmMpc(np.full(2, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, v)
    mpc.set_model(0, base)
    mpc.set_model(1, stiff)
    w = np.full(2, meas[0][0])
    vv = np.full(2, meas[1][0])
    from sim_nodes.dfig import p_mppt_pu
    pm = p_mppt_pu(w)
    r = mpc.step(w, vv, pm, pm, -0.1, 0.2)
    dp = r.p_ref_pu - pm
    assert abs(r.tracking_error_pu) < 1e-9
    assert dp[1] > dp[0]


def test_block_lengths_must_cover_the_horizon(models):
    v = validate({"block_lengths": [1, 2, 3]}, SCHEMA, "test")
    with pytest.raises(ValueError, match="sum to 6, horizon_steps is 100"):
        FarmMpc(np.full(2, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, v)


def test_vectorised_lift_matches_the_library():
    from wfc_ros.core.observables import OBSERVABLE_SETS, lift_units
    from wfc_ros.core.sdmd import lift
    w, v = np.array([0.9, 1.1, 1.2]), np.array([7.0, 9.0, 11.0])
    alpha = np.array([0.02, 0.3, 0.05])
    sets = np.array(["paper", "inverse", "paper"])
    z = lift_units(w, v, alpha, sets)
    for i in range(3):
        np.testing.assert_array_equal(z[i], lift([w[i]], [v[i]], sets[i], alpha[i])[0])
        np.testing.assert_array_equal(z[i], OBSERVABLE_SETS[sets[i]].lift_one(w[i], v[i], alpha[i]))


def test_units_sharing_a_model_get_the_same_matrices(models):
    ms, meas = models
    a = make(ms, n=6)            # one set_model call per unit
    b = FarmMpc(np.full(6, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, validate(QP_ONLY, SCHEMA, "test"))
    b.set_model([0, 3], ms[0])   # group calls only
    b.set_model(range(1, 6, 3), ms[1])
    b.set_model(np.array([2, 5]), ms[2])
    assert b.ready and [b.models[i] for i in range(6)] == [ms[i % 3] for i in range(6)]
    for i in range(3):           # one set of condensed matrices per model, shared by its units
        assert b._unit_mats[i] is b._unit_mats[i + 3]
        assert a._unit_mats[i] is not a._unit_mats[i + 3]
    w, v, pm, pp = measurement(meas, 6)
    ra, rb = a.step(w, v, pm, pp, -0.1, 0.2), b.step(w, v, pm, pp, -0.1, 0.2)
    np.testing.assert_allclose(ra.p_ref_pu, rb.p_ref_pu, atol=1e-12)


@pytest.mark.slow
def test_150_turbines_sharing_their_group_models_stay_well_conditioned():
    """The graph's case (150 turbines, 3 group models) over 30 s of the paper's load step.
    With unscaled droop rows (entries w_i/W = 1/150) OSQP needed up to 415 iterations here
    once rate limits became active (> 50 ms), and with the over-speed bound on every unit
    (omega_upper_bound: all_units) 335 from 26 s on; the limit below is the iteration count
    of the easy steps (25 per termination check) times 4."""
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.closed_loop import InProcessMpc
    from wfc_ros.tools.scenarios import mpc_scenario
    from wfc_ros.tools.history import history_models
    from pathlib import Path
    sc = mpc_scenario(load_scenario(Path(__file__).parent.parent / "config" / "paper_case.yaml",
                                    {"per_turbine": True, "seed": 1, "duration_s": 30.0}), 0.2)
    sim = FarmSim(sc)
    ctrl = InProcessMpc(sim, history_models(sc, per_unit=False), 0.2, {"time_budget_s": 1.0})
    sim.run(30.0, ctrl)
    res = ctrl.results
    assert len(res) == 300 and not any(r.fallback for r in res)
    assert max(r.iterations for r in res) <= 100
    assert np.mean([r.polished for r in res]) > 0.95
    assert max(abs(r.tracking_error_pu) for r in res) < 1e-9


def test_the_over_speed_bound_applies_where_omega_upper_bound_says(models):
    """omega_max (the upper side of eq. 27) binds every unit (all_units), none, or only the
    units that hold a reserve, i.e. have a finite p_hi_pu (deloaded_units, the default)."""
    ms, meas = models
    w, v, pm, pp = measurement(meas)

    def run(mode, om_max, p_hi=None):
        mpc = FarmMpc(np.full(3, 75.0), 0.1, 1.12, 0.7, om_max, 0.045, validate(QP_ONLY, SCHEMA, "test"))
        for i in range(3):
            mpc.set_model(i, ms[i])
        # over-frequency: P down, rotors speed up
        r = mpc.step(w, v, pm, pp, 0.1, 0.2, mpc.bounds(p_hi, omega_upper_bound=mode))
        assert r.fallback == "" and abs(r.tracking_error_pu) < 1e-9
        over = (r.predicted_omega_pu[:, mpc.check] - np.broadcast_to(om_max, (3,))[:, None]).max(axis=1)
        return r, over, r._costs[4]

    peak = run("none", 1.3)[0].predicted_omega_pu.max(axis=1)
    assert np.all(peak > w + 0.04)
    om_max = (w + peak) / 2                                  # every unit's prediction passes it
    r_none, over_none, s_none = run("none", om_max)
    assert np.all(over_none > 0.02) and np.all(s_none < 1e-9)
    r_all, over_all, s_all = run("all_units", om_max)
    assert np.all(over_all <= s_all + 1e-6) and over_all.max() < over_none.max() - 0.01
    r_def, over_def, _ = run("deloaded_units", om_max)      # no unit holds a reserve
    np.testing.assert_array_equal(r_def.p_ref_pu, r_none.p_ref_pu)
    p_hi = np.array([pp[0] + 0.1, np.inf, np.inf])           # unit 0 holds a reserve
    _, over_res, s_res = run("deloaded_units", om_max, p_hi)
    assert over_res[0] <= s_res[0] + 1e-6 and over_res[0] < over_none[0] - 0.02
    assert np.all(over_res[1:] > 0.02) and np.all(s_res[1:] < 1e-9)


@pytest.mark.parametrize("rho_baseline", [0.0, 0.5])
def test_the_cost_split_adds_up_to_the_objective(models, rho_baseline):
    """cost_terms (eq. 22, rho_move, rho_dev, slack, and the baseline term when rho_baseline
    weighs it) at the solution equal OSQP's objective plus the constant terms it leaves out
    (those of omega_0, the previous P_ref and P_MPPT)."""
    ms, meas = models
    mpc = make(ms, rho_baseline=rho_baseline)
    w, v, pm, pp = measurement(meas)
    for k in range(50):   # a history whose MPPT orders follow the speed at 1.5 pu/pu
        mpc.mppt_slope.update(w + 0.01 * np.sin(k / 3.0), pm + 0.015 * np.sin(k / 3.0))
    r = mpc.step(w, v, pm, pp, -0.1, 0.2)
    c = r.cost_terms
    assert all(c[k] >= -1e-9 for k in Objective.TERMS) and c["omega"] > 0 and c["dev"] > 0
    assert ("baseline" in c) is (rho_baseline > 0)
    # the constant OSQP drops: omega term's free part, rho_move pp^2 and rho_dev sum len pm^2,
    # the baseline term's free part
    z = r._prediction
    P0 = np.zeros_like(z[5])
    free = MpcResult(r.p_ref_pu, r.status, 0, 0.0, 0.0, 0.0, "", False, _prediction=(*z[:5], P0),
                     _costs=(*r._costs[:5], r._costs[5])).cost_terms
    total = sum(c.values())
    constant = free["omega"] + free["move"] + free["dev"] + free.get("baseline", 0.0)
    assert total == pytest.approx(r.objective + constant, rel=1e-6)


def test_the_mppt_slope_is_the_orders_regression_on_the_speed_and_zero_until_the_speed_moves():
    from wfc_ros.core.mpc import MpptSlope
    s = MpptSlope(3)
    for k in range(400):
        w = np.array([1.0 + 0.02 * np.sin(k / 5.0), 1.2, 0.9 + 0.01 * np.cos(k / 7.0)])
        got = s.update(w, np.array([0.5 + 1.4 * (w[0] - 1.0), 1.0, 0.3 - 2.0 * (w[2] - 0.9)]))
    assert got[0] == pytest.approx(1.4, rel=1e-6)      # the order follows the speed
    assert got[1] == 0.0                               # held at rated: nothing to tell
    assert got[2] == 0.0                               # a negative slope is not an MPPT law: clipped


def test_headroom_bounds_p_ref_and_saturates_when_the_reserve_runs_out(models):
    """Units holding a reserve: P_ref stays at or below their available power; a requirement
    within the headroom is met exactly on the deloaded baseline; beyond it, every unit sits at
    its available power and the step is flagged saturated (issue 14)."""
    ms, meas = models
    mpc = make(ms)
    w, v, _, _ = measurement(meas)
    p_avail = np.array([0.5, 0.6, 0.4])
    p_del = 0.9 * p_avail                                   # a 10 % reserve
    r = mpc.step(w, v, p_del, p_del, -0.1, 0.2, mpc.bounds(p_avail))   # asks +0.02 pu of 0.05 headroom
    assert not r.saturated and abs(r.tracking_error_pu) < 1e-9
    assert np.all(r.p_ref_pu <= p_avail + 1e-12)
    for _ in range(3):                                      # asks +0.1 pu: more than the reserve
        r = mpc.step(w, v, p_del, r.p_ref_pu, -0.5, 0.2, mpc.bounds(p_avail))
    assert r.saturated and r.fallback == ""
    np.testing.assert_allclose(r.p_ref_pu, p_avail, atol=1e-9)
    assert r.tracking_error_pu < -0.04                      # the shortfall is reported
    # a bound that falls below the last P_ref: down as fast as the rate limit allows
    r = mpc.step(w, v, p_del, p_avail, 0.0, 0.2, mpc.bounds(p_avail - 0.1))
    assert r.fallback == "" and np.all(r.p_ref_pu <= p_avail - 0.045 + 1e-9)


def test_beyond_the_reserve_p_ref_draws_kinetic_energy_and_is_flagged(models):
    """beyond_reserve (p_ref_upper_bound p_avail_then_p_max): within the headroom the available
    power still bounds P_ref; a requirement beyond it is met in full, above the available power
    (the rotors' kinetic energy, as local droop draws it), and the step is flagged saturated."""
    ms, meas = models
    mpc = make(ms)
    w, v, _, _ = measurement(meas)
    p_avail = np.array([0.5, 0.6, 0.4])
    p_del = 0.9 * p_avail
    r = mpc.step(w, v, p_del, p_del, -0.1, 0.2, mpc.bounds(p_avail, beyond_reserve=True))
    assert not r.saturated and abs(r.tracking_error_pu) < 1e-9
    assert np.all(r.p_ref_pu <= p_avail + 1e-12)
    for _ in range(3):                                      # asks +0.1 pu: more than the reserve
        r = mpc.step(w, v, p_del, r.p_ref_pu, -0.5, 0.2, mpc.bounds(p_avail, beyond_reserve=True))
        assert r.fallback == ""
    assert r.saturated and abs(r.tracking_error_pu) < 1e-9
    assert np.any(r.p_ref_pu > p_avail + 1e-6) and np.all(r.p_ref_pu <= 1.12 + 1e-12)
    # its fallback is local droop's allocation, not bounded by the available power
    w[1] = np.nan
    r = mpc.step(w, v, p_del, p_del, -0.5, 0.2, mpc.bounds(p_avail, beyond_reserve=True))
    assert r.fallback and np.allclose(r.p_ref_pu, p_del + 0.1)


def test_an_arx_unit_is_predicted_from_its_own_delays_beside_sdmd_units(models):
    """A unit whose model is an ARX on delays (its state-space form) sits beside SDMD units: the
    stacked maps are padded to its larger state, and its state comes from the delay line of
    the measurements and applied P_ref the MPC was given (by step, or by observe on a step
    allocated without the QP). The MPC's predicted omega for it is the ARX's own prediction
    from those delays under the planned P_ref (wind held)."""
    from wfc_ros.core.arx import fit_arx
    ms, meas = models
    sc = draw_scenarios(1, seed=6, steps=3000)
    w, p = simulate(sc)
    v = sc.v_mps[:, 0]
    arx = fit_arx(w[:, 0], p[:, 0], v, 5)
    mpc = FarmMpc(np.full(3, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045, validate(QP_ONLY, SCHEMA, "test"))
    mpc.set_model(0, arx)
    for i in (1, 2):
        mpc.set_model(i, ms[i])
    w3, v3, pm3, _ = measurement(meas)
    for k in range(2990, 3000):   # unit 0 runs through its recorded samples; P_ref applied before step k is p[k - 1]
        om, vv = w3.copy(), v3.copy()
        om[0], vv[0] = w[k, 0], v[k]
        pp = np.resize(meas[2], 3).copy()
        pp[0] = p[k - 1, 0]
        if k < 2997:   # steps allocated without the QP (policy droop) still feed the delay line
            mpc.observe(om, vv, pp)
            continue
        res = mpc.step(om, vv, pm3, pp, -0.05, 0.2)
        assert res.fallback == ""
    P = res._prediction[5][0] @ mpc.M.T                      # the planned P_ref of unit 0 over the horizon
    u = np.column_stack([P, np.full(mpc.T, v[2999])])
    want = arx.predict(w[2995:3000, 0], np.column_stack([p[2995:2999, 0], v[2995:2999]]), u)
    np.testing.assert_allclose(res.predicted_omega_pu[0], want, rtol=0, atol=1e-9)
    # the SDMD units are still predicted from their lift
    z = ms[1].predict(w3[1], v3[1], np.column_stack([res._prediction[5][1] @ mpc.M.T, np.full(mpc.T, v3[1])]))
    np.testing.assert_allclose(res.predicted_omega_pu[1], z, rtol=0, atol=1e-9)


def test_the_available_power_order_allocation_on_a_known_input():
    """The paper's ref. [11] as a central baseline: the farm's requirement given in the order of
    available power (MW), each unit up to its headroom. Three 1 MW units, baselines 0.5, 0.9,
    0.3 pu, available 0.6, 1.0, 0.3 pu, p_max 1.0; -K_df delta_f = 0.2 * 1.0 Hz on 3 MW = 0.6 MW:
    unit 2 (1.0 available) takes its 0.1 pu of headroom, unit 1 the remaining 0.5 MW, unit 3 nothing."""
    from wfc_ros.core.mpc import available_power_order_allocation
    base, avail, w = np.array([0.5, 0.9, 0.3]), np.array([0.6, 1.0, 0.3]), np.ones(3)
    p = available_power_order_allocation(base, avail, -1.0, 0.2, w, 0.1, 1.0)
    np.testing.assert_allclose(p, [1.0, 1.0, 0.3])
    assert float(w @ (p - base)) == pytest.approx(0.6)
    # over-frequency: the most available lowers first, to p_min
    p = available_power_order_allocation(base, avail, 1.0, 0.2, w, 0.1, 1.0)
    np.testing.assert_allclose(p, [0.5, 0.3, 0.3])
    # more than the headroom: all of it, no more
    p = available_power_order_allocation(base, avail, -10.0, 0.2, w, 0.1, 1.0)
    np.testing.assert_allclose(p, [1.0, 1.0, 1.0])
    # ratings weigh the order: a 2 MW unit at 0.6 pu has more available than a 1 MW one at 1.0
    p = available_power_order_allocation(np.array([0.5, 0.9]), np.array([0.6, 1.0]), -0.5, 0.2,
                                         np.array([2.0, 1.0]), 0.1, 1.0)
    np.testing.assert_allclose(p, [0.65, 0.9])
    # no available power published: the baselines order them
    p = available_power_order_allocation(base, np.full(3, np.nan), -1.0, 0.2, w, 0.1, 1.0)
    np.testing.assert_allclose(p, [1.0, 1.0, 0.3])


def test_the_underspeed_band_caps_the_headroom_of_rotors_near_omega_min():
    """underspeed_band_pu 0.05: a unit at omega_min + 0.02 keeps 0.4 of its headroom above its
    MPPT order, one at omega_min none, one above the band all of it; the capped units have no
    lower side of eq. (27); band 0 caps nothing. Two groups of two units, p_max 1.12."""
    from wfc_ros.core.controller import CONTROLLER_PARAMS, FarmController, GroupState
    states = {1: GroupState(np.array([0.72, 0.70]), np.full(2, 6.5), np.full(2, 0.2), np.full(2, 0.2),
                            1.5, 0.1, 1.12, 0.7, 1.3),
              2: GroupState(np.array([0.9, 1.0]), np.full(2, 8.0), np.full(2, 0.5), np.full(2, 0.5),
                            1.5, 0.1, 1.12, 0.7, 1.3)}
    ctrl = FarmController(validate({"group_ids": [1, 2]}, CONTROLLER_PARAMS, "t"))
    ctrl._ensure_mpc(states)
    *_, b = ctrl._inputs(states)
    np.testing.assert_allclose(b.p_hi_pu, [0.2 + 0.92 * 0.4, 0.2, 1.12, 1.12])
    np.testing.assert_allclose(b.p_short_pu, b.p_hi_pu)
    np.testing.assert_array_equal(b.omega_lo, [False, False, True, True])
    off = FarmController(validate({"group_ids": [1, 2], "underspeed_band_pu": 0.0}, CONTROLLER_PARAMS, "t"))
    off._ensure_mpc(states)
    *_, b0 = off._inputs(states)
    np.testing.assert_allclose(b0.p_hi_pu, 1.12)
    assert b0.omega_lo is None
    # every rotor above the band: the bounds are what they were without the cap
    import dataclasses
    high = {g: dataclasses.replace(s, omega_r_pu=np.full(2, 0.9)) for g, s in states.items()}
    *_, b1 = ctrl._inputs(high)
    np.testing.assert_allclose(b1.p_hi_pu, 1.12)
    assert b1.omega_lo is None
