"""The 10 minutes of measured history before a run, and SDMD models fitted on it.

The paper's MPC starts with models identified from the past 10 min of online measurements
(section IV.A). For a simulated run we make that history: every unit of the scenario runs
for ``history_s`` before t = 0 with its own wind (steps -N..-1 of the same periodic wind
series), under the dispatch-like P_ref of Table I (MPPT, curtailment set-points, droop
response to grid frequency noise). One model per unit is fitted with alpha chosen by holdout.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from sim_nodes.scenario import GroupPlant, Scenario
from wfc_ros.core import models
from wfc_ros.tools.table1 import dispatch_profile, simulate_dispatch


def simulate_history(scenario: Scenario, history_s: float = 600.0, record=()):
    """{group_id: (omega (steps, units), p_ref, v)} over [-history_s, 0). Groups of one DFIG
    make are integrated together, as in the in-process farm (one array, the same steps). With
    record (TurbineArray attributes, e.g. theta), each tuple ends with {name: (steps, units)}."""
    dt = scenario.dt_s
    steps = int(round(history_s / dt))
    makes: dict = {}
    for g in scenario.groups:
        plant = GroupPlant.build(g)
        n = plant.n_units
        v = np.stack([plant.wind.at_step(k) for k in range(-steps, 0)])
        rng = np.random.default_rng(np.random.SeedSequence([int(scenario.grid["seed"]), plant.group_id, 11]))
        dp = np.empty((steps, n))
        cap = np.empty((steps, n))
        for j in range(n):
            dp[:, j], cap[:, j] = dispatch_profile(rng, steps, dt)
        makes.setdefault(plant.dfig, []).append((plant.group_id, v, dp, cap))
    out = {}
    for dfig, groups in makes.items():
        rec = dict.fromkeys(record) if record else None
        w, p = simulate_dispatch(dfig, *(np.hstack([g[i] for g in groups]) for i in (1, 2, 3)), dt, record=rec)
        i = 0
        for gid, v, _, _ in groups:
            n = v.shape[1]
            out[gid] = (w[:, i:i + n], p[:, i:i + n], v)
            if rec:
                out[gid] += ({name: a[:, i:i + n] for name, a in rec.items()},)
            i += n
    return {g["group_id"]: out[g["group_id"]] for g in scenario.groups}


def history_models(scenario: Scenario, history_s: float = 600.0, observables: str = "paper",
                   per_unit: bool = True, method: str = "paper"):
    """{group_id: [model per unit]} fitted on simulate_history by the fitter ``method`` of the
    registry (wfc_ros.core.models: paper, multistep, arx, ...), for control; per_unit=False fits
    one model per group on the unit means (what the identification node does). A model unfit
    for control (models.unfit_for_control) is handled as its fitter says (Fitter.when_unfit):
    replaced by the paper fitter's model with a warning, used with a warning, or used."""
    fitter = models.fitter(method)
    hist = simulate_history(scenario, history_s, record=("theta",))
    out = {}
    for gid, (w, p, v, rec) in hist.items():
        pitch = rec["theta"]   # the blade pitch, deg (the ARX's regime)
        if not per_unit:
            w, p, v, pitch = (a.mean(axis=1, keepdims=True) for a in (w, p, v, pitch))
        out[gid] = []
        for j in range(w.shape[1]):
            where = f"seed {scenario.grid['seed']}, group {gid} unit {j}"
            fit = lambda f: f.fit(w[:, j], p[:, j], v[:, j], scenario.dt_s, pitch_deg=pitch[:, j],  # noqa: E731
                                  for_control=True, observables=observables)
            try:
                m = fit(fitter)
                why = models.unfit_for_control(m) if fitter.when_unfit != "use" else ""
            except ValueError as exc:
                if fitter.when_unfit != "fallback":
                    raise
                m, why = None, str(exc)
            if why and fitter.when_unfit == "fallback":   # the MPC would optimise through it
                warnings.warn(f"{where}: the {fitter.title}: {why}: fit_for_control's SDMD model instead", stacklevel=2)
                m = fit(models.fitter("paper"))
            elif why:   # used as asked: what this fit gives the MPC is the question
                warnings.warn(f"{where}: the {fitter.title} model is unfit for control: {why}", stacklevel=2)
            out[gid].append(m)
    return out


# Pre-run models are a pure function of the scenario's plant, the history's length, the fit and
# the code that simulates and fits: cached_history_models keeps them on disk under a key of all
# of those, so that a second run of the same scenario (wfc up, wfc paper, a campaign again) starts
# without refitting. WFC_MODEL_CACHE moves the folder; "off" turns the cache off.
CACHE_ENV = "WFC_MODEL_CACHE"
_CODE = ("sim_nodes/dfig.py", "sim_nodes/wind.py", "sim_nodes/scenario.py", "sim_nodes/local_control.py",
         "wfc_ros/core/models.py", "wfc_ros/core/sdmd.py", "wfc_ros/core/arx.py", "wfc_ros/core/observables.py",
         "wfc_ros/core/samples.py", "wfc_ros/tools/history.py", "wfc_ros/tools/table1.py")
_code_digest = None


def _cache_dir() -> Path | None:
    import os
    where = os.environ.get(CACHE_ENV, "")
    if where == "off":
        return None
    return Path(where) if where else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "wfc_ros" / "models"


def _cache_key(scenario: Scenario, history_s, observables, per_unit, method) -> str:
    import hashlib
    import json
    global _code_digest
    if _code_digest is None:
        root = Path(__file__).resolve().parents[2]
        h = hashlib.sha256()
        for f in _CODE:
            h.update((root / f).read_bytes())
        _code_digest = h.hexdigest()
    what = {"groups": scenario.groups, "seed": scenario.grid["seed"], "dt_s": scenario.dt_s,
            "history_s": float(history_s), "observables": observables, "per_unit": bool(per_unit),
            "method": method, "code": _code_digest}
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:32]


def cached_history_models(scenario: Scenario, history_s: float = 600.0, observables: str = "paper",
                          per_unit: bool = True, method: str = "paper"):
    """history_models, read from the cache when the same plant, history, fit and code made them
    before (written there otherwise)."""
    import json
    import os
    d = _cache_dir()
    if d is None:
        return history_models(scenario, history_s, observables=observables, per_unit=per_unit, method=method)
    f = d / f"{_cache_key(scenario, history_s, observables, per_unit, method)}.json"
    try:
        doc = json.loads(f.read_text())
        return {int(g): [models.model_from_dict(m, str(f)) for m in ms] for g, ms in doc.items()}
    except (OSError, ValueError, KeyError, TypeError):
        pass   # not there yet, or unreadable: fit
    out = history_models(scenario, history_s, observables=observables, per_unit=per_unit, method=method)
    try:
        d.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({str(g): [m.to_dict() for m in ms] for g, ms in out.items()}))
        tmp.replace(f)   # atomic: a concurrent reader sees the whole file or none
    except OSError:
        pass   # a cache that cannot be written costs only the next fit
    return out


def save_models(models: dict, out_dir) -> dict:
    """Write group_<id>[_unit<j>].json; returns {group_id: [paths]}."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for gid, ms in models.items():
        paths[gid] = []
        for j, m in enumerate(ms):
            f = out_dir / (f"group_{gid}.json" if len(ms) == 1 else f"group_{gid}_unit{j}.json")
            m.save(f)
            paths[gid].append(str(f))
    return paths
