"""The second turbine make (issue 15): the NREL 5 MW reference turbine from its published data."""
import numpy as np
import pytest

from sim_nodes.dfig import (MODE_CENTRAL, MODE_MPPT, NREL_K_PU, DfigParams, TurbineArray, cp_nrel5mw, make_values,
                            nrel5mw_cp_table, p_mppt_nrel)
from wfc_ros.core.params import ParamError

NREL = DfigParams.for_make("nrel_5mw")


def test_cp_is_the_published_table_and_bilinear_between_its_nodes():
    pitch, tsr, cp = nrel5mw_cp_table()
    assert cp.shape == (26, 36) and tsr[0] == 2.0 and tsr[-1] == 14.5 and pitch[0] == -5.0 and pitch[-1] == 30.0
    L, T = np.meshgrid(tsr, pitch, indexing="ij")
    np.testing.assert_allclose(cp_nrel5mw(L, T), np.maximum(cp, 0.0), atol=1e-12)  # every node
    mid = cp_nrel5mw(np.array([7.25]), np.array([0.5]))[0]
    i, j = list(tsr).index(7.0), list(pitch).index(0.0)
    assert mid == pytest.approx(cp[i:i + 2, j:j + 2].mean())                 # the cell's centre
    assert cp[:, pitch == 0.0].max() == pytest.approx(0.465861)              # peak at TSR 7.5
    assert tsr[cp[:, pitch == 0.0].argmax()] == 7.5


def test_mppt_curve_against_the_published_cp_table():
    """Below rated the baseline torque law holds the table's optimal tip-speed ratio and gives
    its peak power; rated power is reached near the published 11.4 m/s rated wind."""
    pitch, tsr, cp = nrel5mw_cp_table()
    cp_max = cp[:, pitch == 0.0].max()
    v = np.array([6.0, 7.0, 8.0, 9.0, 10.0])
    arr = TurbineArray(NREL, v.size).init_steady_state(v)
    lam = NREL.tip_speed_coeff * arr.omega_r / v
    np.testing.assert_allclose(lam, 7.5, atol=0.02)
    np.testing.assert_allclose(arr.p_e, NREL.aero_power_coeff * cp_max * v ** 3, rtol=2e-3)
    np.testing.assert_allclose(arr.theta, 0.0)
    vr = np.linspace(10.5, 12.5, 81)
    p = TurbineArray(NREL, vr.size).init_steady_state(vr).p_e
    v_rated = vr[np.argmax(p >= 1.0 - 1e-9)]
    assert 11.0 <= v_rated <= 11.8, v_rated
    # the law itself: k omega^3 in region 2, rated power from 99 % of rated speed
    assert p_mppt_nrel(np.array([0.9]))[0] == pytest.approx(NREL_K_PU * 0.729)
    assert p_mppt_nrel(np.array([1.188, 1.2]))[0] == pytest.approx(1.0)
    # the tip-speed coefficient is R times the speed base (rated 12.1 rpm = 1.2 pu)
    assert NREL.tip_speed_coeff == pytest.approx(63.0 * 12.1 / 1.2 * 2 * np.pi / 60)


@pytest.mark.parametrize("v", [6.0, 8.0, 10.0, 11.4, 13.0, 16.0, 20.0, 24.0])
def test_steady_state_holds_across_the_wind_range(v):
    arr = TurbineArray(NREL, 1).init_steady_state(np.array([v]))
    w0, p0 = arr.omega_r.copy(), arr.p_e.copy()
    for _ in range(300):
        arr.integrate(np.array([v]), np.full(1, MODE_MPPT), np.zeros(1), np.zeros(1))
    assert abs(arr.omega_r[0] - w0[0]) < 2e-3 and abs(arr.p_e[0] - p0[0]) < 2e-3


def test_inertia_from_the_published_rotor_inertia():
    # H = J w^2 / (2 S): 38 759 227 kg m^2 at 12.1 / 1.2 rpm, 5 MW (NREL/TP-500-38060)
    w = 12.1 / 1.2 * 2 * np.pi / 60
    assert NREL.h_turbine_s == pytest.approx(0.5 * 38_759_227 * w * w / 5e6)
    arr = TurbineArray(NREL, 1).init_steady_state(np.array([8.0]))
    w0 = arr.omega_r[0]
    p_cmd = arr.p_e + 0.05
    for _ in range(10):  # 1 s with 0.05 pu more electrical power: the inertia law
        arr.integrate(np.array([8.0]), np.full(1, MODE_CENTRAL), p_cmd, np.zeros(1))
    expected = -0.05 * 1.0 / (2 * (NREL.h_turbine_s + NREL.h_generator_s) * w0)
    assert arr.omega_r[0] - w0 == pytest.approx(expected, rel=0.25)  # the converter's lag and rate limit


def test_make_values_the_scenario_sets_win_and_controllers_belong_to_their_make():
    v = make_values({"turbine_model": "nrel_5mw", "h_turbine_s": 5.0, "speed_control": "ge"},
                    {"h_turbine_s"})
    assert v["h_turbine_s"] == 5.0 and v["speed_control"] == "nrel" and v["pitch_gain_schedule_deg"] > 6
    with pytest.raises(ValueError, match="speed_control 'ge' is not a controller of turbine_model 'nrel_5mw'"):
        make_values({"turbine_model": "nrel_5mw", "speed_control": "ge"}, {"speed_control"})
    assert make_values({"turbine_model": "ge_1.5mw", "speed_control": "ge"}, set())["speed_control"] == "ge"


def test_a_scenario_with_another_makes_controller_is_refused(tmp_path):
    from wfc_ros.tools.scenarios import load_scenario
    f = tmp_path / "bad.yaml"
    f.write_text("grid:\n  ros__parameters:\n    group_ids: [1]\n"
                 "turbine_group_1:\n  ros__parameters:\n    turbine_model: nrel_5mw\n    speed_control: ge\n")
    with pytest.raises(ParamError, match="turbine_group_1: speed_control 'ge' is not a controller"):
        load_scenario(f)
