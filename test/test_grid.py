import pytest

from sim_nodes.grid import Grid


def test_steady_without_disturbance():
    g = Grid({"load_step_pu": 0.0}).initialise(120.0)
    for _ in range(100):
        g.integrate(0.1, 120.0)
    assert g.frequency_hz == pytest.approx(50.0, abs=1e-9)


def test_sizing_follows_penetration():
    g = Grid({"wind_penetration": 0.53, "hydro_loading_pu": 0.3}).initialise(106.0)
    assert g.p_load0_mw == pytest.approx(200.0)
    assert g.s_hydro_mw == pytest.approx(94.0 / 0.3)


def test_load_step_drops_frequency_and_governor_responds():
    g = Grid({}).initialise(120.0)
    f, ph = [], []
    for _ in range(200):
        g.integrate(0.1, 120.0)
        f.append(g.frequency_hz)
        ph.append(g.p_hydro_mw)
    assert min(f) < 49.9
    assert f[-1] > min(f)                 # the governor recovers frequency
    assert max(ph) > ph[0]                # by raising hydro power (after the water-column dip)


def test_more_wind_power_raises_frequency():
    a = Grid({}).initialise(120.0)
    b = Grid({}).initialise(120.0)
    for _ in range(30):
        a.integrate(0.1, 120.0)
        b.integrate(0.1, 130.0)
    assert b.frequency_hz > a.frequency_hz


class EulerGrid(Grid):
    """The reference: forward Euler on the same rates and sub-steps."""
    def _advance(self, x, h, p_wind_mw, on):
        d, _ = self._rates(x, p_wind_mw, on)
        return tuple(xi + h * di for xi, di in zip(x, d))


@pytest.mark.parametrize("loading", [0.3, 0.97])  # the paper case; a gate that hits its upper limit
def test_rk4_steps_are_within_0_1_mhz_of_a_0_1_ms_euler_reference(loading):
    """Every grid output of the default integrator (RK4, 5 ms sub-steps) against forward Euler
    at 0.1 ms, over 60 s with the paper's load step and a wind power that moves every step."""
    import math
    vals = {"hydro_loading_pu": loading}
    fast = Grid(vals).initialise(120.0)
    ref = EulerGrid({**vals, "grid_substep_s": 1e-4}).initialise(120.0)
    worst = {"frequency_hz": 0.0, "delta_f_hz": 0.0, "rocof_hz_per_s": 0.0, "p_hydro_mw": 0.0}
    saturated = False
    for k in range(600):
        p_wind = 120.0 - 6.0 * min(k / 100.0, 1.0) + 2.0 * math.sin(0.37 * k)
        fast.integrate(0.1, p_wind)
        ref.integrate(0.1, p_wind)
        for name in worst:
            worst[name] = max(worst[name], abs(getattr(fast, name) - getattr(ref, name)))
        y = (5.0 / 1.0) * fast.x_lag1 + (1.0 - 5.0) * fast.x_lag3
        saturated |= fast.gate0 - 20.0 * y >= fast.v["gov_pmax_pu"]
    assert worst["frequency_hz"] < 1e-4 and worst["delta_f_hz"] < 1e-4
    assert worst["rocof_hz_per_s"] < 1e-4    # Hz/s over a 0.1 s step
    assert worst["p_hydro_mw"] < 1e-3 * fast.s_hydro_mw
    assert saturated == (loading > 0.9)


TGOV1 = {"governor": "tgov1", "tgov1_r_pu": 0.05, "tgov1_t1_s": 0.5, "tgov1_t2_s": 3.0, "tgov1_t3_s": 10.0}


def test_tgov1_steady_then_the_load_step_settles_at_the_droop_deviation():
    """The steam unit (TGOV1): steady before the step; after it the frequency settles where the
    governor's droop and the load's damping share the step: delta_w = -dP / (S / R + D_load P_load)."""
    g = Grid({**TGOV1, "load_step_pu": 0.0}).initialise(120.0)
    for _ in range(50):
        g.integrate(0.1, 120.0)
    assert abs(g.delta_f_hz) < 1e-9 and g.p_hydro_mw == pytest.approx(g.p_load0_mw - 120.0)
    g = Grid(TGOV1).initialise(120.0)
    f = []
    for _ in range(1200):
        g.integrate(0.1, 120.0)
        f.append(g.frequency_hz)
    v = g.v
    dw = -v["load_step_pu"] * g.p_load0_mw / (g.s_hydro_mw / v["tgov1_r_pu"] + v["d_load_pu"] * g.p_load0_mw * 1.05)
    assert f[-1] == pytest.approx(50.0 * (1.0 + dw), abs=2e-3)
    assert min(f) < f[-1] - 0.05           # a nadir below the settled value


def test_tgov1_valve_stops_at_its_limit():
    g = Grid({**TGOV1, "tgov1_vmax_pu": 0.85, "hydro_loading_pu": 0.8}).initialise(120.0)
    for _ in range(600):
        g.integrate(0.1, 120.0)
    assert g.x_lag1 <= 0.85 + 1e-9 and g.p_hydro_mw <= 0.85 * g.s_hydro_mw + 1e-6
    free = Grid({**TGOV1, "hydro_loading_pu": 0.8}).initialise(120.0)
    for _ in range(600):
        free.integrate(0.1, 120.0)
    assert free.frequency_hz > g.frequency_hz + 0.05     # the limit costs frequency


def test_tgov1_rk4_is_within_0_1_mhz_of_a_0_1_ms_euler_reference():
    import math
    fast = Grid(TGOV1).initialise(120.0)
    ref = EulerGrid({**TGOV1, "grid_substep_s": 1e-4}).initialise(120.0)
    worst = 0.0
    for k in range(300):
        p_wind = 120.0 - 6.0 * min(k / 100.0, 1.0) + 2.0 * math.sin(0.37 * k)
        fast.integrate(0.1, p_wind)
        ref.integrate(0.1, p_wind)
        worst = max(worst, abs(fast.frequency_hz - ref.frequency_hz))
    assert worst < 1e-4
