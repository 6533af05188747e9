"""Deloaded DFIGs (issue 14): the available-power estimate, the reserve held in steady state by
over-speed or pitch, and frequency response drawn from it that lasts."""
import dataclasses

import numpy as np
import pytest

from sim_nodes.dfig import MODE_CENTRAL, MODE_DROOP, MODE_MPPT, DfigParams, TurbineArray, aero_power_pu

WINDS = np.array([6.0, 8.0, 10.0, 14.0])   # below rated (two), near rated, above rated


def deloaded(reserve=0.1, **kw):
    p = dataclasses.replace(DfigParams(), reserve_pu=reserve, **kw)
    return TurbineArray(p, WINDS.size).init_steady_state(WINDS)


def hold(arr, seconds, mode, dp, v=WINDS):
    n = arr.n
    for _ in range(int(round(seconds / 0.1))):
        arr.integrate(v, np.full(n, mode), np.zeros(n), np.broadcast_to(dp, (n,)))


def test_available_power_is_the_mppt_steady_state():
    for speed_control in ("ge", "static"):
        p = dataclasses.replace(DfigParams(), speed_control=speed_control)
        mppt = TurbineArray(p, WINDS.size).init_steady_state(WINDS)
        hold(mppt, 60.0, MODE_MPPT, 0.0)    # MPPT at constant wind stays where it started
        np.testing.assert_allclose(mppt.p_e, mppt.available_power(WINDS), atol=2e-3)
        np.testing.assert_allclose(mppt.p_avail, mppt.p_e, atol=2e-3)
        np.testing.assert_allclose(mppt.p_deload, mppt.p_avail)   # no reserve: nothing held back
    assert TurbineArray(DfigParams(), 1).available_power(np.array([25.0]))[0] == pytest.approx(1.0)


def test_the_reserve_is_held_by_over_speed_below_rated_and_pitch_above():
    mppt = TurbineArray(DfigParams(), WINDS.size).init_steady_state(WINDS)
    arr = deloaded(0.1)
    p_avail = arr.available_power(WINDS)
    np.testing.assert_allclose(arr.p_e, 0.9 * p_avail, rtol=1e-9)
    # at 6 m/s the rotor over-speeds (pitch 0) to shed 10 %; where that would pass omega_max
    # the pitch sheds the rest, and above rated only the pitch can
    w_max = DfigParams().omega_max_pu
    assert arr.theta[0] == 0.0 and mppt.omega_r[0] < arr.omega_r[0] < w_max
    assert np.all(arr.theta[1:] > 0.0) and np.allclose(arr.omega_r[1:], w_max)
    # an equilibrium: at constant wind the plant stays there, the reserve held
    hold(arr, 60.0, MODE_MPPT, 0.0)
    np.testing.assert_allclose(arr.p_e, 0.9 * p_avail, atol=2e-3)
    assert np.all(aero_power_pu(arr.p, arr.omega_r, WINDS, arr.theta) == pytest.approx(arr.p_e, abs=2e-3))


def test_droop_from_the_reserve_lasts_and_the_rotor_does_not_slow_down():
    """An offset of half the 10 % reserve is still delivered after 120 s, the rotor at a new
    equilibrium; without a reserve, GE's torque loop takes it back below rated."""
    arr = deloaded(0.1)
    p_del = arr.p_deload.copy()
    dp = 0.5 * 0.1 * arr.p_avail
    w_mppt = TurbineArray(DfigParams(), WINDS.size).init_steady_state(WINDS).omega_r
    hold(arr, 120.0, MODE_DROOP, dp)
    np.testing.assert_allclose(arr.p_e, p_del + dp, atol=3e-3)
    # the support comes from the aerodynamic headroom, not from the rotor: P_m meets P_e
    # within 2 % of P_avail (the 6 m/s rotor, on the flat of the cp curve, approaches its new
    # speed with a time constant of about 80 s) and every rotor is above its MPPT speed
    p_m = aero_power_pu(arr.p, arr.omega_r, WINDS, arr.theta)
    assert np.all(p_m > arr.p_e - 0.02 * arr.p_avail) and np.all(arr.omega_r > w_mppt)
    mppt = TurbineArray(DfigParams(), WINDS.size).init_steady_state(WINDS)
    p0 = mppt.p_e.copy()
    hold(mppt, 60.0, MODE_DROOP, dp)
    assert np.all(mppt.p_e[:2] - p0[:2] < 0.5 * dp[:2])      # below rated: withdrawn by the speed loop


def test_support_is_withdrawn_below_omega_min():
    """An offset far beyond the reserve drains the rotor until omega_min, where the unit falls
    back to its deloaded order instead of stalling."""
    arr = deloaded(0.1)
    hold(arr, 120.0, MODE_DROOP, 0.5, v=np.full(WINDS.size, 6.0))
    assert np.all(arr.omega_r >= DfigParams().omega_min_pu - 0.02)


def test_central_commands_bypass_the_deloaded_order():
    arr = deloaded(0.1)
    cmd = arr.p_deload + 0.02
    for _ in range(300):
        arr.integrate(WINDS, np.full(WINDS.size, MODE_CENTRAL), cmd, np.full(WINDS.size, 0.3))
    np.testing.assert_allclose(arr.p_e, cmd, atol=1e-6)


def test_bad_reserve_is_refused():
    from wfc_ros.core.params import ParamError, validate
    from sim_nodes.dfig import DFIG_PARAMS
    for bad in (-0.1, 0.6):
        with pytest.raises(ParamError, match="reserve_pu"):
            validate({"reserve_pu": bad}, {p.name: p for p in DFIG_PARAMS}, "turbine_group_1")


def test_a_state_recorded_before_the_reserve_fields_reads_as_nan():
    """Bags recorded before p_avail_pu / p_deload_pu existed still load; the new fields are NaN
    and the metrics that need them say None."""
    from types import SimpleNamespace
    from wfc_ros.core.runlog import GROUP_FIELDS
    from wfc_ros.ros.convert import group_fields
    old = SimpleNamespace(**{f: [1.0, 1.1] for f in GROUP_FIELDS if f not in ("p_avail_pu", "p_deload_pu")})
    out = group_fields(old)
    assert np.isnan(out["p_avail_pu"]).all() and out["p_avail_pu"].shape == (2,)
    np.testing.assert_allclose(out["omega_r_pu"], [1.0, 1.1])


def test_the_p_ref_bound_of_a_deloaded_unit_is_its_available_power_or_p_max():
    """The controller bounds a reserve-holding unit's P_ref by its published p_avail_pu (the
    default) or, with p_ref_upper_bound p_max, by its converter limit; the droop requirement
    is taken on the deloaded order either way, and a unit without a reserve gets no bound."""
    from wfc_ros.core.controller import CONTROLLER_PARAMS, FarmController, GroupState
    from wfc_ros.core.params import validate
    one = np.ones(2)
    states = {1: GroupState(one, 9 * one, 0.5 * one, 0.45 * one, 1.5, 0.1, 1.12, 0.7, 1.3,
                            np.array([0.5, 0.6]), np.array([0.45, 0.54])),
              2: GroupState(one, 9 * one, 0.5 * one, 0.5 * one, 1.5, 0.1, 1.12, 0.7, 1.3)}
    pm = np.full(4, 0.5)
    for mode, hi in (("p_avail", [0.5, 0.6]), ("p_max", [1.12, 1.12])):
        ctrl = FarmController(validate({"group_ids": [1, 2], "p_ref_upper_bound": mode}, CONTROLLER_PARAMS, "t"))
        base, p_hi = ctrl._headroom(states, pm)
        np.testing.assert_array_equal(base, [0.45, 0.54, 0.5, 0.5])
        np.testing.assert_array_equal(p_hi, [*hi, np.inf, np.inf])


def test_the_cp_max_estimate_is_the_headroom_a_rotor_can_hold():
    """p_avail_estimate cp_max: a deloaded rotor at omega_max holds 98 % of its published
    available power and cannot hold 103 %; GE's power curve understates it (the
    rotor holds 103 % of that with pitch to spare)."""
    winds = np.array([8.0, 10.0])     # below rated, where the rotor sits at omega_max

    def ordered(share, estimate):
        arr = TurbineArray(dataclasses.replace(DfigParams(), reserve_pu=0.1, p_avail_estimate=estimate),
                           winds.size).init_steady_state(winds)
        cmd = share * arr.p_avail
        for _ in range(400):          # 40 s
            arr.integrate(winds, np.full(winds.size, MODE_CENTRAL), cmd, np.zeros(winds.size))
        return arr, cmd, aero_power_pu(arr.p, arr.omega_r, winds, arr.theta)

    w_max = DfigParams().omega_max_pu
    curve = TurbineArray(DfigParams(), winds.size).available_power(winds)
    cpmax = TurbineArray(dataclasses.replace(DfigParams(), p_avail_estimate="cp_max"), winds.size)
    assert np.all(cpmax.available_power(winds) > 1.04 * curve)
    assert cpmax.available_power(np.array([25.0]))[0] == pytest.approx(1.0)   # at most rated
    held, cmd, p_m = ordered(0.98, "cp_max")
    np.testing.assert_allclose(held.p_e, cmd, atol=2e-3)
    np.testing.assert_allclose(p_m, held.p_e, atol=2e-3)
    assert np.all(held.omega_r > w_max - 0.01)
    short, cmd, p_m = ordered(1.03, "cp_max")
    assert np.all((p_m < short.p_e - 5e-3) | (short.omega_r < w_max - 0.1))   # losing speed
    spare, cmd, p_m = ordered(1.03, "power_curve")
    np.testing.assert_allclose(spare.p_e, cmd, atol=2e-3)
    assert np.all(spare.theta > 0.1) and np.all(spare.omega_r > w_max - 0.01)
