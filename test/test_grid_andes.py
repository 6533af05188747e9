"""The ANDES grid backend (issue 17): events, lock-step and a run on the IEEE 14-bus case."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim_nodes.grid_andes import AndesGrid, make_grid

ROOT = Path(__file__).resolve().parent.parent
IEEE14 = {"grid_model": "andes", "andes_case": "ieee14/ieee14_full.xlsx", "andes_farm_bus": 14,
          "andes_load_scale": 1.5, "f_ref_hz": 60.0, "load_step_pu": 0.05, "load_step_time_s": 0.5}
P_FARM_MW = 117.0

pytest.importorskip("andes")


def test_without_andes_the_backend_says_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "andes", None)
    with pytest.raises(ValueError, match="requirements-andes.txt"):
        make_grid({"grid_model": "andes"})
    assert type(make_grid({})).__name__ == "Grid"      # the one-machine model needs nothing


def test_a_clean_start_and_the_load_step_at_its_time():
    g = make_grid(IEEE14).initialise(P_FARM_MW)
    assert isinstance(g, AndesGrid) and g.ss.TDS.test_ok is True
    assert g.p_wind_mw / (g.p_wind_mw + g.p_hydro_mw) == pytest.approx(0.34, abs=0.02)   # the farm's share
    f = []
    for _ in range(10):                        # 1 s: the step at 0.5 s
        g.integrate(0.1, P_FARM_MW)
        f.append(g.frequency_hz)
    assert max(abs(x - 60.0) for x in f[:5]) < 1e-4           # steady before the step
    assert f[-1] < 60.0 - 0.02 and g.rocof_hz_per_s < 0.0     # falling after it
    loads = np.asarray(g.ss.PQ.Ppf.v)[[g.ss.PQ.idx2uid(i) for i in g.loads]]
    np.testing.assert_allclose(loads, g.p_load_set0 * 1.05)
    assert g.p_load_mw(1.0, 0.0) == pytest.approx(g.p_load0_mw * 1.05)


def test_the_farm_injection_moves_the_frequency_both_ways():
    up, down = (make_grid({**IEEE14, "load_step_pu": 0.0}).initialise(P_FARM_MW) for _ in range(2))
    for _ in range(10):
        up.integrate(0.1, P_FARM_MW + 10.0)
        down.integrate(0.1, P_FARM_MW - 10.0)
    assert up.frequency_hz > 60.0 > down.frequency_hz


def test_a_generator_trip_at_its_time():
    """GENROU_5 (35 MW, EXST1 exciter) tripped at 1 s by an ANDES Toggle. (Tripping GENROU_2,
    whose ESST3A exciter then sees no field current, makes ANDES diverge: say so, not hang.)"""
    g = make_grid({**IEEE14, "load_step_pu": 0.0, "andes_trip_generator": "GENROU_5",
                   "andes_trip_time_s": 1.0}).initialise(P_FARM_MW)
    u = lambda: g.ss.GENROU.u.v[g.ss.GENROU.idx2uid("GENROU_5")]   # noqa: E731
    for _ in range(9):
        g.integrate(0.1, P_FARM_MW)
    assert u() == 1 and abs(g.delta_f_hz) < 1e-4
    for _ in range(5):
        g.integrate(0.1, P_FARM_MW)
    assert u() == 0 and g.delta_f_hz < -0.05
    bad = make_grid({**IEEE14, "load_step_pu": 0.0, "andes_trip_generator": "GENROU_2",
                     "andes_trip_time_s": 0.35}).initialise(P_FARM_MW)
    with pytest.raises(RuntimeError, match="did not converge"):
        for _ in range(10):
            bad.integrate(0.1, P_FARM_MW)


def test_a_farm_bus_that_is_not_in_the_case():
    with pytest.raises(ValueError, match="andes_farm_bus 99"):
        make_grid({**IEEE14, "andes_farm_bus": 99}).initialise(P_FARM_MW)


def test_the_frequency_must_be_the_cases():
    with pytest.raises(ValueError, match="60 Hz system"):
        make_grid({**IEEE14, "f_ref_hz": 50.0}).initialise(P_FARM_MW)


@pytest.mark.graph
def test_the_14_bus_case_through_the_graph_equals_in_process(tmp_path):
    out = {}
    for path, extra in (("in-process", ["--in-process"]), ("ros-graph", [])):
        r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--scenario",
                            str(ROOT / "config" / "ieee14_andes.yaml"), "--policy", "mpc", "--out",
                            str(tmp_path / path), *extra], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        out[path] = json.loads((tmp_path / path / "metrics.json").read_text())
    a, b = out["in-process"], out["ros-graph"]
    assert a["grid_model"] == b["grid_model"] == "andes"
    assert a["nadir_hz"] == pytest.approx(b["nadir_hz"], abs=1e-9)
    assert 59.5 < a["nadir_hz"] < 60.0 and a["mpc"]["fallbacks"] == 0
