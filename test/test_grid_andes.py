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
pytestmark = pytest.mark.slow     # ANDES time-domain runs of seconds each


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


def test_a_grid_leaves_no_log_directory_behind(tmp_path, monkeypatch):
    """ANDES makes a fresh <tmp>/andes-* log directory each time its logger is set up without a
    path; a campaign of ANDES runs used to leave hundreds in /tmp."""
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    make_grid({**IEEE14, "load_step_pu": 0.0}).initialise(P_FARM_MW)
    assert not list(tmp_path.glob("andes-*"))


def test_the_farm_injection_moves_the_frequency_both_ways():
    up, down = (make_grid({**IEEE14, "load_step_pu": 0.0}).initialise(P_FARM_MW) for _ in range(2))
    for _ in range(10):
        up.integrate(0.1, P_FARM_MW + 10.0)
        down.integrate(0.1, P_FARM_MW - 10.0)
    assert up.frequency_hz > 60.0 > down.frequency_hz


def test_a_generator_trip_at_its_time():
    """GENROU_5 (35 MW) disconnected at 1 s: ANDES Toggles open its bus's lines; from then on it
    is out of the centre of inertia. A machine that shares its bus with a load is refused."""
    g = make_grid({**IEEE14, "load_step_pu": 0.0, "andes_trip_generator": "GENROU_5",
                   "andes_trip_time_s": 1.0}).initialise(P_FARM_MW)
    assert g.trip_lines and all(d in g.trip_lines for d in g.ss.Toggle.dev.v)
    out = lambda: g.in_service[g.ss.GENROU.idx2uid("GENROU_5")] == 0   # noqa: E731
    for _ in range(9):
        g.integrate(0.1, P_FARM_MW)
    assert not out() and abs(g.delta_f_hz) < 1e-4
    for _ in range(5):
        g.integrate(0.1, P_FARM_MW)
    assert out() and g.delta_f_hz < -0.05
    lines = [g.ss.Line.u.v[g.ss.Line.idx2uid(i)] for i in g.trip_lines]
    assert lines == [0] * len(lines)
    with pytest.raises(ValueError, match="bus 2 also has a load"):      # GENROU_2 shares its bus with a load
        make_grid({**IEEE14, "andes_trip_generator": "GENROU_2"}).initialise(P_FARM_MW)


def test_a_run_that_andes_cannot_continue_stops_with_the_way_out():
    """Kundur's machine 2 (area 1) disconnected while the farm feeds area 2, constant-power
    loads: ANDES stops right after the trip. The step says so, with the way out, and does not
    go on as if it had advanced."""
    g = make_grid({**KUNDUR, "andes_trip_generator": "2"}).initialise(P_FARM_KUNDUR_MW)
    with pytest.raises(RuntimeError, match="did not converge.*constant_impedance"):
        for _ in range(20):
            g.integrate(0.1, P_FARM_KUNDUR_MW)
    ok = make_grid({**KUNDUR, "andes_trip_generator": "2", "andes_load_model": "constant_impedance"}).initialise(P_FARM_KUNDUR_MW)
    for _ in range(20):
        ok.integrate(0.1, P_FARM_KUNDUR_MW)
    assert ok.t == pytest.approx(2.0) and ok.delta_f_hz < -0.1     # falling, 1 s after the trip


def test_a_farm_bus_that_is_not_in_the_case():
    with pytest.raises(ValueError, match="andes_farm_bus 99"):
        make_grid({**IEEE14, "andes_farm_bus": 99}).initialise(P_FARM_MW)


def test_the_frequency_must_be_the_cases():
    with pytest.raises(ValueError, match="60 Hz system"):
        make_grid({**IEEE14, "f_ref_hz": 50.0}).initialise(P_FARM_MW)


@pytest.mark.graph
@pytest.mark.parametrize("case, duration, nadir_range", [("ieee14_andes", ["--duration", "12"], (59.5, 60.0)),
                                                        ("kundur_andes", ["--duration", "6"], (58.9, 59.4))])
def test_each_andes_case_through_the_graph_equals_in_process(tmp_path, case, duration, nadir_range):
    """The two paths, not the latency (bench/ measures it): with the default 50 ms budget a
    solve slowed by a loaded machine falls back in one path only (seen: 58 ms in-process)."""
    out = {}
    for path, extra in (("in-process", ["--in-process"]), ("ros-graph", [])):
        r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--scenario",
                            str(ROOT / "config" / f"{case}.yaml"), "--policy", "mpc", *duration, "--out",
                            str(tmp_path / path), "--mpc-set", "time_budget_s=1.0", *extra],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        out[path] = json.loads((tmp_path / path / "metrics.json").read_text())
    a, b = out["in-process"], out["ros-graph"]
    assert a["grid_model"] == b["grid_model"] == "andes" and a["mpc"]["settings"] == {"time_budget_s": 1.0}
    assert a["nadir_hz"] == pytest.approx(b["nadir_hz"], abs=1e-9)
    assert nadir_range[0] < a["nadir_hz"] < nadir_range[1] and a["mpc"]["fallbacks"] == 0


def _nadir(grid, p_farm_mw, steps):
    f = []
    for _ in range(steps):
        grid.integrate(0.1, p_farm_mw)
        f.append(grid.frequency_hz)
    return min(f)


KUNDUR = {"grid_model": "andes", "andes_case": "kundur/kundur_full.xlsx", "andes_farm_bus": 8,
          "andes_load_scale": 1.0, "andes_dispatch": "displaced", "f_ref_hz": 60.0, "load_step_pu": 0.0,
          "andes_trip_generator": "4", "andes_trip_time_s": 1.0}
P_FARM_KUNDUR_MW = 940.0


def test_the_one_machine_equivalent_of_the_14_bus_case():
    """sfr_equivalent: the aggregate of the case's machines and TGOV1 governors; with the farm's
    power held, its nadir is within 0.05 Hz of ANDES's (issue 17's cross-check, open loop)."""
    from sim_nodes.grid_andes import sfr_equivalent
    a = make_grid(IEEE14).initialise(P_FARM_MW)
    eq = sfr_equivalent(a)
    g = a.ss.GENROU
    sn = np.asarray(g.Sn.v, float)
    assert eq["governor"] == "tgov1" and eq["d_load_pu"] == 0.0
    assert eq["h_system_s"] == pytest.approx(float(np.asarray(g.M.vin) @ sn) / 2.0 / sn.sum())
    assert eq["hydro_loading_pu"] * sn.sum() == pytest.approx(a.p_hydro_mw)
    assert eq["load_step_pu"] * (a.p_hydro_mw + P_FARM_MW) == pytest.approx(0.05 * a.p_load0_mw)
    e = make_grid({**IEEE14, "grid_model": "andes_sfr"}).initialise(P_FARM_MW)
    assert type(e).__name__ == "AndesEquivalentGrid" and e.p_load0_mw == pytest.approx(a.p_hydro_mw + P_FARM_MW)
    na, ne = _nadir(a, P_FARM_MW, 100), _nadir(e, P_FARM_MW, 100)
    assert na < 59.95 and abs(na - ne) < 0.05


def test_kundur_clean_start_the_cases_own_line_trip_off_and_the_generator_trip():
    """Kundur's two-area case with a third of its generation from the farm: a clean start, the
    case file's own line trip switched off, machine 4 tripped at 1 s; its one-machine equivalent
    (the machines that stay, the trip as a load step) is within 0.05 Hz of ANDES's nadir."""
    # the trip's MW as a load step: the equivalent's event is the machine's output at t = 0
    a = make_grid(KUNDUR).initialise(P_FARM_KUNDUR_MW)
    assert a.ss.TDS.test_ok is True and a.case_events_off.get("Toggle")
    assert 0.30 <= a.p_wind_mw / (a.p_wind_mw + a.p_hydro_mw) <= 0.5
    e = make_grid({**KUNDUR, "grid_model": "andes_sfr"}).initialise(P_FARM_KUNDUR_MW)
    f = [_nadir(a, P_FARM_KUNDUR_MW, 1) for _ in range(10)]
    assert max(abs(x - 60.0) for x in f) < 1e-3                  # steady up to the trip
    na, ne = min(_nadir(a, P_FARM_KUNDUR_MW, 200), min(f)), _nadir(e, P_FARM_KUNDUR_MW, 210)
    assert a.in_service[a.ss.GENROU.idx2uid(4)] == 0
    assert na < 59.5 and abs(na - ne) < 0.05


def test_a_generator_that_is_not_in_the_case():
    with pytest.raises(ValueError, match="not a GENROU of"):
        make_grid({**IEEE14, "andes_trip_generator": "GENROU_9"}).initialise(P_FARM_MW)


def test_a_line_trip_at_its_time():
    """Kundur's tie line Line_8 (one of three between the areas) opened at 2 s: the event is a
    scenario parameter; the power swings between the areas, the frequency hardly moves."""
    g = make_grid({**KUNDUR, "andes_trip_generator": "", "andes_trip_line": "Line_8",
                   "andes_line_trip_time_s": 2.0}).initialise(P_FARM_KUNDUR_MW)
    u = lambda: g.ss.Line.u.v[g.ss.Line.idx2uid("Line_8")]   # noqa: E731
    for _ in range(19):
        g.integrate(0.1, P_FARM_KUNDUR_MW)
    assert u() == 1
    for _ in range(10):
        g.integrate(0.1, P_FARM_KUNDUR_MW)
    assert u() == 0 and abs(g.delta_f_hz) < 0.05
    with pytest.raises(ValueError, match="not a line of"):
        make_grid({**KUNDUR, "andes_trip_line": "Line_99"}).initialise(P_FARM_KUNDUR_MW)
