import numpy as np
import pytest

from sim_nodes.dfig import (MODE_CENTRAL, MODE_DROOP, MODE_MPPT, DfigParams, TurbineArray, cp_ge,
                            p_mppt_pu)

P = DfigParams()


def run(arr, v_series, mode, p_cmd=None, dp=None, record=None):
    n = arr.n
    p_cmd = np.zeros(n) if p_cmd is None else p_cmd
    dp = np.zeros(n) if dp is None else dp
    for v in v_series:
        arr.integrate(v, np.full(n, mode), p_cmd, dp)
        if record is not None:
            record.append((arr.omega_r.copy(), arr.p_e.copy(), arr.theta.copy()))


def test_cp_surface_matches_published_maximum():
    lam = np.linspace(3, 15, 12001)
    cp = cp_ge(lam, np.zeros_like(lam))
    assert cp.max() == pytest.approx(0.517, abs=1e-3)          # model-data.md
    assert lam[cp.argmax()] == pytest.approx(8.8, abs=0.1)


def test_mppt_curve_is_the_ge_characteristic():
    # omega_ref = -0.67 P^2 + 1.42 P + 0.51 below the knee
    p = np.array([0.2, 0.4, 0.6])
    w = -0.67 * p ** 2 + 1.42 * p + 0.51
    np.testing.assert_allclose(p_mppt_pu(w), p, atol=1e-12)
    assert p_mppt_pu(np.array([1.2]))[0] == pytest.approx(1.0)


@pytest.mark.parametrize("control", ["static", "ge"])
@pytest.mark.parametrize("v", [6.0, 7.5, 9.0, 10.5, 11.4, 13.0, 16.0, 20.0, 24.0])
def test_steady_state_across_wind_range(v, control):
    from dataclasses import replace
    arr = TurbineArray(replace(P, speed_control=control), 1).init_steady_state(np.array([v]))
    w0 = arr.omega_r.copy()
    run(arr, [np.array([v])] * 300, MODE_MPPT)  # 30 s
    assert abs(arr.omega_r[0] - w0[0]) / 30.0 < 1e-5
    # at the equilibrium the aerodynamic power equals the power order (MPPT or rated)
    assert arr.p_mech(np.array([v]))[0] == pytest.approx(arr.p_e[0], abs=1e-4)


@pytest.mark.parametrize("control", ["static", "ge"])
def test_pitch_only_above_rated(control):
    """Static map: the pitch never moves below rated. GE: pitch and torque loops share the
    speed error omega_g - omega_ref (OpenIPSL Turbine_Model), so below rated the pitch stays at
    0 in a steady wind and moves only in gusts that take omega_g above its lagged reference."""
    from dataclasses import replace
    p = replace(P, speed_control=control)
    rng = np.random.default_rng(3)
    below = 8.0 + 1.0 * np.sin(np.arange(600) * 0.05) + 0.3 * rng.standard_normal(600)
    above = 15.0 + 1.0 * np.sin(np.arange(600) * 0.05)
    arr = TurbineArray(p, 2).init_steady_state(np.array([below[0], above[0]]))
    theta, over = [], []
    for v in np.column_stack([below, above]):
        over.append(arr.omega_g[0] > arr.omega_ref[0] if control == "ge" else False)
        arr.integrate(v, np.full(2, MODE_MPPT), np.zeros(2), np.zeros(2))
        theta.append(arr.theta.copy())
    theta = np.array(theta)
    assert theta[:, 1].min() > 1.0
    if control == "static":
        assert theta[:, 0].max() == 0.0
    else:
        starts = [k for k in range(1, len(theta)) if theta[k, 0] > 0 and theta[k - 1, 0] == 0]
        assert all(over[k] for k in starts)
        steady = TurbineArray(p, 1).init_steady_state(np.array([8.0]))
        run(steady, [np.array([8.0])] * 300, MODE_MPPT)
        assert steady.theta[0] == 0.0


def test_energy_balance_of_drive_train():
    rng = np.random.default_rng(1)
    v = 9.0 + np.cumsum(0.05 * rng.standard_normal((300, 4)), axis=0)
    arr = TurbineArray(P, 4).init_steady_state(v[0])
    e0 = arr.stored_energy()
    modes = [MODE_MPPT, MODE_DROOP, MODE_CENTRAL, MODE_CENTRAL]
    for k in range(300):
        cmd = np.array([0, 0, 0.5 + 0.2 * np.sin(k / 7), 0.3])
        arr.integrate(v[k], np.array(modes), cmd, np.array([0.0, 0.05, 0.05, 0.05]))
    residual = arr.stored_energy() - e0 - (arr.e_mech - arr.e_elec - arr.e_damp)
    assert np.all(np.abs(residual) <= 1e-3 * arr.e_mech)


def test_limits_respected_under_extreme_commands():
    n_sub = int(round(0.1 / P.substep_s))
    h = 0.1 / n_sub
    arr = TurbineArray(P, 3).init_steady_state(np.array([7.0, 10.0, 14.0]))
    prev_pe, prev_th = arr.p_e.copy(), arr.theta.copy()
    for k in range(200):
        cmd = np.full(3, 5.0 if (k // 20) % 2 else -5.0)  # bang-bang far outside the limits
        arr.integrate(np.array([7.0, 10.0, 14.0 + 6 * ((k // 30) % 2)]), np.full(3, MODE_CENTRAL), cmd, np.zeros(3))
        assert np.all(arr.p_e >= P.p_min_pu - 1e-12) and np.all(arr.p_e <= P.p_max_pu + 1e-12)
        assert np.all(np.abs(arr.p_e - prev_pe) <= P.p_rate_pu_per_s * h * n_sub + 1e-12)
        assert np.all(arr.theta >= 0) and np.all(arr.theta <= P.pitch_max_deg)
        assert np.all(np.abs(arr.theta - prev_th) <= P.pitch_rate_deg_per_s * 0.1 + 1e-9)
        prev_pe, prev_th = arr.p_e.copy(), arr.theta.copy()


def test_substep_convergence_and_stiff_stability():
    v = 9.0 + 0.8 * np.sin(np.arange(100) * 0.3)
    res = {}
    for h in (0.001, 0.01, 0.05):
        arr = TurbineArray(DfigParams(substep_s=h), 1).init_steady_state(np.array([v[0]]))
        for k in range(100):
            arr.integrate(np.array([v[k]]), np.array([MODE_DROOP]), np.zeros(1), np.array([0.08]))
        res[h] = arr.omega_r[0]
    assert abs(res[0.01] - res[0.001]) < 1e-3
    assert abs(res[0.05] - res[0.001]) < 1e-2  # the shaft discretisation is exact: no blow-up


def test_min_speed_protection_withdraws_support():
    arr = TurbineArray(P, 1).init_steady_state(np.array([6.0]))
    for _ in range(300):
        arr.integrate(np.array([6.0]), np.array([MODE_DROOP]), np.zeros(1), np.array([0.3]))
    assert arr.omega_r[0] > P.omega_min_pu - 0.02


@pytest.mark.parametrize("lag", [0, 1])
def test_the_published_wind_is_the_step_own_wind_unless_a_lag_is_set(lag):
    """Sample k carries the hub wind the rotor meets over [t_k, t_k+1] (the pairing the models
    are fitted on), or the wind of step k - lag when the anemometer lags on purpose."""
    from pathlib import Path
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario(Path(__file__).parent.parent / "config" / "paper_case.yaml",
                       {"duration_s": 1.0, "wind_measurement_lag_steps": lag})
    sim = FarmSim(sc)
    log = sim.run(1.0)
    for p in sim.plants:
        v = log.group_array(p.group_id, "wind_speed_mps")
        for k in range(len(v)):
            np.testing.assert_array_equal(v[k], p.wind.at_step(k - lag))


@pytest.mark.parametrize("control", ["ge", "static"])
def test_a_central_order_that_follows_mppt_moves_as_local_droop_does(control):
    """central_order follow_mppt: a central P_ref of MPPT + offset, sent once per step from the
    step's start, gives exactly local droop with that offset (whose MPPT order moves within the
    step); held, it does not."""
    v = 9.0 + 1.5 * np.sin(np.arange(150) * 0.05)
    offset = np.array([0.06, 0.0])
    out = {}
    for name, order, mode in (("droop", "hold", MODE_DROOP), ("follow", "follow_mppt", MODE_CENTRAL),
                              ("hold", "hold", MODE_CENTRAL)):
        arr = TurbineArray(DfigParams(speed_control=control, central_order=order), 2).init_steady_state(np.full(2, v[0]))
        for vk in v:
            arr.integrate(np.full(2, vk), np.full(2, mode), arr.p_mppt() + offset, offset)
        out[name] = arr.omega_r.copy()
    np.testing.assert_allclose(out["follow"], out["droop"], rtol=0, atol=1e-12)
    assert np.max(np.abs(out["hold"] - out["droop"])) > 1e-6


def test_a_deloaded_units_central_order_is_the_same_held_or_following():
    """With a reserve the unit's own order, (1 - reserve) P_avail, is fixed within the step, so
    follow_mppt and hold command the same: the reserve results do not depend on central_order."""
    v = 8.0 + 1.5 * np.sin(np.arange(150) * 0.05)
    out = {}
    for order in ("hold", "follow_mppt"):
        arr = TurbineArray(DfigParams(reserve_pu=0.1, central_order=order), 2).init_steady_state(np.full(2, v[0]))
        for vk in v:
            arr.integrate(np.full(2, vk), np.full(2, MODE_CENTRAL), arr.p_deload + np.array([0.03, 0.0]), np.zeros(2))
        out[order] = (arr.omega_r.copy(), arr.p_e.copy())
    np.testing.assert_array_equal(out["hold"][0], out["follow_mppt"][0])
    np.testing.assert_array_equal(out["hold"][1], out["follow_mppt"][1])


def test_stacked_arrays_integrate_each_unit_as_alone():
    """TurbineArray.stacked: the units of several arrays in one, each integrating bit for bit
    as in its own array; UNIT_STATE names every per-unit array (a new one would be shared)."""
    params = DfigParams()
    parts = []
    for n, v in ((2, 7.0), (3, 11.0)):
        a = TurbineArray(params, n)
        a.init_steady_state(np.full(n, v))
        parts.append(a)
    per_unit = {k for k, x in vars(parts[1]).items() if isinstance(x, np.ndarray) and x.shape == (3,)}
    assert per_unit == set(TurbineArray.UNIT_STATE)
    both = TurbineArray.stacked(parts)
    assert both.n == 5
    for k in range(20):
        p_ref = [np.full(2, 0.4 + 0.01 * k), np.full(3, 0.9)]
        for a, p in zip(parts, p_ref):
            a.integrate(np.full(a.n, 8.0), np.full(a.n, MODE_CENTRAL), p, np.zeros(a.n))
        both.integrate(np.full(5, 8.0), np.full(5, MODE_CENTRAL), np.concatenate(p_ref), np.zeros(5))
    for name in TurbineArray.UNIT_STATE:
        assert np.array_equal(getattr(both, name), np.concatenate([getattr(a, name) for a in parts])), name
    with pytest.raises(ValueError, match="share"):
        TurbineArray.stacked([parts[0], TurbineArray(DfigParams.for_make("nrel_5mw"), 1)])
