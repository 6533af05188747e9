"""The pre-run models' cache: the same models as a fit, read back instead of refitted for the
same plant, history, fit and code; another scenario or "off" fits again."""
import numpy as np


def test_cached_models_equal_the_fit_and_are_read_back(tmp_path, monkeypatch):
    import wfc_ros.tools.history as history
    from wfc_ros.tools.scenarios import load_scenario
    monkeypatch.setenv("WFC_MODEL_CACHE", str(tmp_path / "cache"))
    sc = load_scenario("config/paper_case.yaml")
    fits, fit = [], history.history_models
    monkeypatch.setattr(history, "history_models", lambda *a, **k: fits.append(1) or fit(*a, **k))
    first = history.cached_history_models(sc, 60.0, per_unit=False)
    again = history.cached_history_models(sc, 60.0, per_unit=False)
    assert len(fits) == 1 and len(list((tmp_path / "cache").glob("*.json"))) == 1
    for g in first:
        assert np.array_equal(first[g][0].A, again[g][0].A) and np.array_equal(first[g][0].B, again[g][0].B)
        assert first[g][0].to_dict() == again[g][0].to_dict()
    other = load_scenario("config/paper_case.yaml", {"seed": 2})
    history.cached_history_models(other, 60.0, per_unit=False)
    history.cached_history_models(sc, 60.0, per_unit=False, method="arx")
    assert len(fits) == 3
    monkeypatch.setenv("WFC_MODEL_CACHE", "off")
    history.cached_history_models(sc, 60.0, per_unit=False)
    assert len(fits) == 4
