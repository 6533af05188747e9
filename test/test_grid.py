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
