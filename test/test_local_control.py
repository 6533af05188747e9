import numpy as np
import pytest

from sim_nodes.dfig import MODE_CENTRAL, MODE_DROOP, MODE_MPPT
from sim_nodes.local_control import LocalControl


def make(**kw):
    kw.setdefault("local_mode", "droop")
    return LocalControl(n_units=3, kdf_pu_per_hz=0.2, p_min_pu=0.1, p_max_pu=1.12,
                        command_timeout_s=0.35, **kw)


def test_local_droop_sign():
    c = make()
    mode, _, dp = c.orders(0.0, -0.3)
    assert (mode == MODE_DROOP).all()
    np.testing.assert_allclose(dp, 0.06)  # under-frequency: produce more


def test_fresh_command_overrides_and_stale_falls_back():
    c = make()
    c.accept_command(1.0, [0.5, 0.6, 0.7])
    mode, p, _ = c.orders(1.0, 0.0)
    assert (mode == MODE_CENTRAL).all()
    np.testing.assert_allclose(p, [0.5, 0.6, 0.7])
    mode, _, _ = c.orders(1.3, 0.0)  # 0.3 s old: still fresh
    assert (mode == MODE_CENTRAL).all()
    mode, _, _ = c.orders(1.4, 0.0)  # 0.4 s old: stale
    assert (mode == MODE_DROOP).all()
    assert c.counters.stale == 1


def test_future_command_not_used():
    c = make()
    c.accept_command(2.0, [0.5, 0.5, 0.5])
    mode, _, _ = c.orders(1.0, 0.0)
    assert (mode != MODE_CENTRAL).all()


def test_nan_and_inf_rejected_and_counted():
    c = make()
    reason = c.accept_command(0.0, [np.nan, np.inf, 0.5])
    assert reason
    mode, p, _ = c.orders(0.0, 0.0)
    assert list(mode) == [MODE_DROOP, MODE_DROOP, MODE_CENTRAL]
    assert np.isfinite(p).all()
    assert c.counters.rejected == 2


def test_out_of_range_clamped_and_counted():
    c = make()
    c.accept_command(0.0, [-5.0, 2.0, 0.5])
    _, p, _ = c.orders(0.0, 0.0)
    np.testing.assert_allclose(p, [0.1, 1.12, 0.5])
    assert c.counters.clamped == 2


def test_wrong_length_refused():
    c = make()
    assert c.accept_command(0.0, [0.5]) is not None
    mode, _, _ = c.orders(0.0, 0.0)
    assert (mode == MODE_DROOP).all()
    assert c.counters.wrong_shape == 1


def test_mppt_local_mode():
    c = LocalControl(n_units=2, local_mode="mppt")
    mode, _, _ = c.orders(0.0, -1.0)
    assert (mode == MODE_MPPT).all()


def test_droop_deadband_and_insensitivity():
    c = make(fsm_deadband_hz=0.05, fsm_insensitivity_hz=0.01)
    assert c.orders(0.0, -0.04)[2][0] == 0.0                    # inside the deadband
    np.testing.assert_allclose(c.orders(0.1, -0.15)[2], 0.02)   # 0.2 * (0.15 - 0.05)
    # a move of 5 mHz (below the 10 mHz insensitivity) leaves the response where it was
    np.testing.assert_allclose(c.orders(0.2, -0.155)[2], 0.02)
    np.testing.assert_allclose(c.orders(0.3, -0.17)[2], 0.024)
    np.testing.assert_allclose(c.orders(0.4, +0.15)[2], -0.02)  # symmetric: over-frequency lowers P
    assert c.orders(0.5, 0.0)[2][0] == 0.0


def test_lfsm_o_answers_over_frequency_only_above_its_threshold():
    plain = make(local_mode="mppt")
    assert plain.orders(0.0, 0.5)[2][0] == 0.0                  # MPPT gives no response by default
    c = make(local_mode="mppt", lfsm_o=True, lfsm_o_threshold_hz=0.2, lfsm_o_kdf_pu_per_hz=0.4)
    assert c.orders(0.0, 0.19)[2][0] == 0.0
    assert c.orders(0.0, -0.5)[2][0] == 0.0                     # under-frequency: nothing (no reserve)
    mode, _, dp = c.orders(0.0, 0.45)
    assert (mode == MODE_MPPT).all()
    np.testing.assert_allclose(dp, -0.1)                        # -0.4 * (0.45 - 0.2)


def envelope_control(n=2):
    return LocalControl(n_units=n, local_mode="droop", p_min_pu=0.1, p_max_pu=1.12, p_rate_pu_per_s=0.45,
                        omega_min_pu=0.7, dt_s=0.1)


def test_hostile_writer_jumping_between_the_limits_moves_a_unit_only_at_the_rate_limit():
    c = envelope_control()
    omega, mppt, pe = np.full(2, 1.1), np.full(2, 0.6), np.full(2, 0.6)
    applied = []
    for k in range(20):
        c.accept_command(k * 0.1, [0.1, 1.12] if k % 2 else [1.12, 0.1], now_s=k * 0.1)
        mode, p, _ = c.orders(k * 0.1, 0.0, omega, mppt, pe)
        assert (mode == MODE_CENTRAL).all()
        applied.append(p.copy())
    applied = np.array(applied)
    steps = np.abs(np.diff(np.vstack([pe, applied]), axis=0))
    assert steps.max() <= 0.045 + 1e-12          # 0.45 pu/s x 0.1 s, from the unit's own power on
    assert applied.min() >= 0.1 and applied.max() <= 1.12
    assert c.counters.rate_limited == 40           # every entry of every step was held back


def test_the_first_command_after_local_mode_moves_from_the_order_applied_in_it():
    """Back from local mode (the MPC was away), the rate limit starts from the order the unit
    applied in its local mode, not from its electrical power, which lags that order."""
    c = envelope_control()
    omega, mppt = np.full(2, 1.1), np.full(2, 0.6)
    p_e, p_order = np.full(2, 0.58), np.full(2, 0.62)      # the converter behind the order
    c.accept_command(0.0, [0.9, 0.3], now_s=0.0)
    _, p, _ = c.orders(0.0, 0.0, omega, mppt, p_e, p_order)
    np.testing.assert_allclose(p, [0.62 + 0.045, 0.62 - 0.045])


def test_future_stamped_command_is_refused_and_keeps_the_current_one():
    c = envelope_control()
    assert c.accept_command(1.0, [0.5, 0.5], now_s=1.0) is None
    reason = c.accept_command(1.1, [1.12, 1.12], now_s=1.0)
    assert "after the step being taken" in reason and c.counters.future == 1
    mode, p, _ = c.orders(1.0, 0.0, np.full(2, 1.1), np.full(2, 0.6), np.full(2, 0.5))
    assert (mode == MODE_CENTRAL).all() and np.allclose(p, 0.5)


def test_no_support_beyond_mppt_below_omega_min_and_a_ramp_back():
    c = envelope_control()
    omega, mppt, pe = np.array([0.65, 1.0]), np.array([0.2, 0.6]), np.array([0.2, 0.6])
    c.accept_command(0.0, [0.25, 0.62], now_s=0.0)
    _, p, _ = c.orders(0.0, 0.0, omega, mppt, pe)
    assert p[0] == 0.2 and p[1] == 0.62 and c.counters.underspeed == 1
    # back above omega_min: the support returns at the rate limit, not in one jump
    c.accept_command(0.1, [0.6, 0.62], now_s=0.1)
    _, p, _ = c.orders(0.1, 0.0, np.array([0.75, 1.0]), mppt, pe)
    assert p[0] == pytest.approx(0.245)


@pytest.mark.parametrize("order", ["follow_mppt", "hold"])
def test_a_jumping_writer_moves_the_applied_order_only_at_the_rate_limit_whatever_the_central_order(order):
    """The plant under a writer jumping between p_min and p_max: the order each unit applies
    (p_ref_pu of its state) moves at most p_rate_pu_per_s per second, also when the central
    order follows the unit's MPPT order within the step (central_order follow_mppt)."""
    from pathlib import Path
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario(Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml",
                       {"central_order": order, "duration_s": 4.0})
    sim = FarmSim(sc)
    n = {p.group_id: p.n_units for p in sim.plants}
    log = sim.run(4.0, lambda k, t, f, s: {g: np.full(m, 1.12 if k % 2 else 0.1) for g, m in n.items()})
    for p in sim.plants:
        applied = log.group_array(p.group_id, "p_ref_pu")
        moves = np.abs(np.diff(applied[1:], axis=0))            # from the first commanded step on
        assert moves.max() <= p.control.p_rate_pu_per_s * sc.dt_s * (1 + 1e-9)
        assert moves.max() >= 0.9 * p.control.p_rate_pu_per_s * sc.dt_s  # the writer does push


def test_the_adaptive_droops_laws_on_known_inputs():
    """Each peer's gain on a known state, delta_f -0.3 Hz and K_df 0.2 (plain droop: +0.06 pu):
    droop_underspeed ramps out from 0.75 pu to omega_min 0.7; droop_variable scales by the
    available power; droop_ke by (omega^2 - 0.49) / (1 - 0.49)."""
    omega = np.array([1.0, 0.725, 0.69])
    p_avail = np.array([1.0, 0.5, 0.2])
    c = make(local_mode="droop_underspeed", omega_min_pu=0.7, underspeed_withdraw_pu=0.75)
    np.testing.assert_allclose(c.orders(0.0, -0.3, omega, p_avail_pu=p_avail)[2], [0.06, 0.03, 0.0])
    c = make(local_mode="droop_variable", omega_min_pu=0.7)
    np.testing.assert_allclose(c.orders(0.0, -0.3, omega, p_avail_pu=p_avail)[2], [0.06, 0.03, 0.012])
    c = make(local_mode="droop_ke", omega_min_pu=0.7, ke_gain_omega_ref_pu=1.0)
    ke = np.array([1.0, (0.725 ** 2 - 0.49) / 0.51, 0.0])
    np.testing.assert_allclose(c.orders(0.0, -0.3, omega, p_avail_pu=p_avail)[2], 0.06 * ke)
    mode, _, _ = c.orders(0.0, -0.3, omega, p_avail_pu=p_avail)
    assert (mode == MODE_DROOP).all()          # a droop in the message's terms
    # over-frequency: the same gains, the other sign
    np.testing.assert_allclose(c.orders(0.0, 0.3, omega, p_avail_pu=p_avail)[2], -0.06 * ke)


def test_an_adaptive_droop_without_its_input_or_with_speeds_below_omega_min_is_refused():
    c = make(local_mode="droop_variable", omega_min_pu=0.7)
    with pytest.raises(ValueError, match="available power is needed"):
        c.orders(0.0, -0.3, np.ones(3))
    with pytest.raises(ValueError, match="rotor speed is needed"):
        make(local_mode="droop_ke", omega_min_pu=0.7).orders(0.0, -0.3)
    with pytest.raises(ValueError, match="underspeed_withdraw_pu .* must be above omega_min_pu"):
        make(local_mode="droop_underspeed", omega_min_pu=0.8, underspeed_withdraw_pu=0.75)
    with pytest.raises(ValueError, match="ke_gain_omega_ref_pu .* must be above"):
        make(local_mode="droop_ke", omega_min_pu=1.1)
    make(local_mode="droop", omega_min_pu=1.1)      # plain droop does not use them


def test_an_adaptive_droop_runs_in_the_farm_and_gives_less_than_droop_at_low_speed():
    """Through FarmSim: the paper's case at 6 m/s in every group, an 8 % event; the KE gain
    gives less support than plain droop in the first 5 s (rotors near omega_min)."""
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import default_scenario, load_scenario
    out = {}
    for mode in ("droop", "droop_ke", "droop_underspeed", "droop_variable"):
        sc = load_scenario(default_scenario(), {"control_mode": mode, "wind_mean_mps": 6.0, "load_step_pu": 0.08,
                                                "duration_s": 6.0})
        log = FarmSim(sc).run(6.0)
        out[mode] = float(np.asarray(log.p_wind_mw)[-1] - np.asarray(log.p_wind_mw)[4])
    assert out["droop"] > 0
    for mode in ("droop_ke", "droop_underspeed", "droop_variable"):
        assert out[mode] < out["droop"], out


def test_each_turbine_its_own_mean_wind_and_a_wrong_count_is_refused():
    """wind_means_mps: one mean per turbine (a wake model's), turbulence about each; an
    aggregated group takes their mean; a list of the wrong length names the group."""
    from sim_nodes.scenario import GroupPlant, GROUP_NODE_PARAMS
    from wfc_ros.core.params import ParamError, validate
    means = [8.0, 6.0, 5.5, 5.0]
    v = validate({"n_turbines": 4, "per_turbine": True, "wind_means_mps": means, "turbulence_ref": 0.0},
                 GROUP_NODE_PARAMS, "test")
    plant = GroupPlant.build(v)
    np.testing.assert_allclose(plant.wind.at_step(0), means)
    agg = GroupPlant.build({**v, "per_turbine": False})
    np.testing.assert_allclose(agg.wind.at_step(0), [np.mean(means)])
    default = GroupPlant.build(validate({"n_turbines": 4, "per_turbine": True, "turbulence_ref": 0.0},
                                        GROUP_NODE_PARAMS, "test"))
    np.testing.assert_allclose(default.wind.at_step(0), 9.0)     # wind_mean_mps
    with pytest.raises(ParamError, match="wind_means_mps has 3 values, expected one per turbine"):
        GroupPlant.build({**v, "wind_means_mps": means[:3]})
