"""`wfc wake`: each turbine's mean wind in a farm layout from a wake model, written into
scenario files that run per turbine.

The wake model is NREL's FLORIS (`floris` on PyPI, pinned in requirements-wake.txt), its
default Gauss-curl hybrid wake with Crespo-Hernandez added turbulence: a steady,
controls-oriented model of the mean field. It is used once, here: the scenario files record
every turbine's mean wind (``wind_means_mps``) and the inputs and version that gave it, so a
run reproduces without FLORIS. The project's own turbulence (IEC normal turbulence, Kaimal
spectrum) goes on top of each turbine's mean at run time.

Left out: wake advection (a gust or a change of output upstream reaches the next column about
80 s later at 7 m/s over 560 m), meandering and the wakes' response to the turbines' own power
changes during the event. Over a 60 s event each turbine keeps the mean deficit of its
pre-event operating point: the waked rows are slower, not slower and varying.

The make is the project's GE 1.5 MW: its power curve is the MPPT steady state of the plant
model (TurbineArray's available-power table), its rotor the one its aerodynamic coefficient
implies (0.5 rho A / 1.5 MW), and its thrust coefficient the actuator-disc relation to its
power coefficient (Cp = 4a(1-a)^2, Ct = 4a(1-a), a <= 1/3): momentum theory, which gives less
thrust than a real rotor's (about 0.55 against 0.8 below rated for a V80), so the deficits are on
the low side.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import yaml

AIR_DENSITY_KG_PER_M3 = 1.225
WAKE_REQUIREMENT = "requirements-wake.txt"


REPO_ROOT = Path(__file__).resolve().parents[2]


def shown_path(path) -> str:
    """A path as a scenario's header names it: from the source tree's root when inside it."""
    p = Path(path).resolve()
    return str(p.relative_to(REPO_ROOT)) if p.is_relative_to(REPO_ROOT) else str(path)


def load_layout(path) -> dict:
    """A layout file (config/layouts/*.yaml): name, x_m, y_m, turbines_per_column."""
    path = Path(path)
    try:
        lay = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot read the layout: {exc}") from None
    x, y = lay.get("x_m"), lay.get("y_m")
    if not isinstance(x, list) or not isinstance(y, list) or len(x) != len(y) or not x:
        raise ValueError(f"{path}: a layout needs x_m and y_m lists of the same length")
    per = int(lay.get("turbines_per_column", len(x)))
    if len(x) % per:
        raise ValueError(f"{path}: {len(x)} turbines do not make columns of {per}")
    return {"name": lay.get("name", path.stem), "x_m": [float(v) for v in x], "y_m": [float(v) for v in y],
            "turbines_per_column": per, "path": shown_path(path)}


def rotor_diameter_m(params, rating_mw: float) -> float:
    """The rotor the aerodynamic coefficient implies: coeff = 0.5 rho A / P_rated (eq. 1)."""
    area = params.aero_power_coeff * rating_mw * 1e6 / (0.5 * AIR_DENSITY_KG_PER_M3)
    return math.sqrt(4.0 * area / math.pi)


def default_make() -> tuple:
    """(DFIG data, rating [MW], hub height [m]) of the layout scenarios' make: the group
    parameters' defaults (the GE 1.5 MW), as a scenario that sets none of them runs it."""
    from sim_nodes.dfig import DfigParams
    from sim_nodes.scenario import GROUP_NODE_PARAMS
    return (DfigParams(), GROUP_NODE_PARAMS["turbine_rating_mw"].default,
            GROUP_NODE_PARAMS["hub_height_m"].default)


def thrust_from_power_coefficient(cp) -> np.ndarray:
    """Ct of the actuator disc with power coefficient cp: 4a(1-a)^2 = cp for a <= 1/3."""
    cp = np.clip(np.asarray(cp, float), 0.0, 16.0 / 27.0)
    a = np.zeros_like(cp)
    lo, hi = np.zeros_like(cp), np.full_like(cp, 1.0 / 3.0)
    for _ in range(60):                      # bisection: 4a(1-a)^2 rises on [0, 1/3]
        a = 0.5 * (lo + hi)
        below = 4.0 * a * (1.0 - a) ** 2 < cp
        lo, hi = np.where(below, a, lo), np.where(below, hi, a)
    return 4.0 * a * (1.0 - a)


def floris_turbine(params, rating_mw: float, hub_height_m: float, wind_mps=None) -> dict:
    """The FLORIS turbine definition of a make of the plant model (module doc)."""
    from sim_nodes.dfig import TurbineArray
    v = np.arange(3.0, 25.01, 0.5) if wind_mps is None else np.asarray(wind_mps, float)
    arr = TurbineArray(params, v.size)
    p_pu = np.asarray(arr.available_power(v), float)
    d = rotor_diameter_m(params, rating_mw)
    cp = p_pu * rating_mw * 1e6 / (0.5 * AIR_DENSITY_KG_PER_M3 * math.pi * d * d / 4.0 * v ** 3)
    return {"turbine_type": params.turbine_model, "rotor_diameter": d, "hub_height": float(hub_height_m),
            "TSR": 8.0,
            "power_thrust_table": {"ref_air_density": AIR_DENSITY_KG_PER_M3, "ref_tilt": 0.0,
                                   "cosine_loss_exponent_yaw": 1.88, "cosine_loss_exponent_tilt": 1.88,
                                   "wind_speed": [0.0, 2.99, *v.tolist(), 25.01, 50.0],
                                   "power": [0.0, 0.0, *(p_pu * rating_mw * 1e3).tolist(), 0.0, 0.0],
                                   "thrust_coefficient": [0.0, 0.0, *thrust_from_power_coefficient(cp).tolist(),
                                                          0.0, 0.0]}}


def wake_winds(layout: dict, direction_deg: float, speed_mps: float, turbulence_intensity: float,
               params, rating_mw: float, hub_height_m: float) -> dict:
    """Each turbine's rotor-averaged mean wind and turbulence intensity, by FLORIS (module doc)."""
    try:
        import floris
        from floris import FlorisModel
    except ImportError:
        raise RuntimeError(f"wfc wake needs FLORIS: pip install -r {WAKE_REQUIREMENT}") from None
    fm = FlorisModel("defaults")
    fm.set(layout_x=layout["x_m"], layout_y=layout["y_m"], wind_directions=[float(direction_deg)],
           wind_speeds=[float(speed_mps)], turbulence_intensities=[float(turbulence_intensity)],
           turbine_type=[floris_turbine(params, rating_mw, hub_height_m)], reference_wind_height=hub_height_m)
    fm.run()
    u = np.asarray(fm.turbine_average_velocities, float)[0]
    ti = np.asarray(fm.core.flow_field.turbulence_intensity_field, float)
    ti = ti.reshape(ti.shape[0], ti.shape[1], -1).mean(axis=2)[0] if ti.ndim >= 2 else np.full(u.size, np.nan)
    return {"wind_means_mps": u.tolist(), "turbulence_intensity": ti.tolist(),
            "floris_version": floris.__version__, "wake_model": "FLORIS defaults (gch: Gauss-curl hybrid "
            "velocity deficit, Crespo-Hernandez added turbulence)",
            "direction_deg": float(direction_deg), "speed_mps": float(speed_mps),
            "turbulence_intensity_ambient": float(turbulence_intensity)}


# The layout scenarios' shared values: the project's GE 1.5 MW, per turbine, GE's speed controller.
# turbulence_ref 0.041: the IEC sigma I_ref (0.75 V + 5.6) equals the wake model's ambient 6 %
# of 8 m/s at one hub (the aggregated scenarios' 0.027 stands for the average over a row).
LAYOUT_SHARED = {"dt_s": 0.1, "seed": 1, "kdf_pu_per_hz": 0.3, "control_mode": "mppt", "per_turbine": True,
                 "turbulence_ref": 0.041}


def turbulence_ref_for(ti: float, speed_mps: float) -> float:
    """The IEC I_ref whose sigma at speed_mps is ti * speed_mps."""
    return ti * speed_mps / (0.75 * speed_mps + 5.6)


def scenario_text(layout: dict, winds: dict, grid: dict, title: str, shared: dict | None = None) -> str:
    """A per-turbine scenario params file: one group per column of the layout, each turbine's
    mean wind recorded, the wake model's inputs and version in its header; ``grid``: the grid
    node's section (a template scenario's)."""
    per = layout["turbines_per_column"]
    u = np.asarray(winds["wind_means_mps"])
    n_groups = u.size // per
    inputs = {k: winds[k] for k in ("wake_model", "floris_version", "direction_deg", "speed_mps",
                                    "turbulence_intensity_ambient")}
    head = [f"# {title}",
            f"# Layout {layout['name']} ({layout['path']}): {u.size} GE 1.5 MW turbines in {n_groups} groups, one",
            f"# per column of {per}, numbered from the west, each turbine modelled (per_turbine). Each",
            "# turbine's mean wind is the wake model's, recorded here by `wfc wake` so that a run does not",
            "# need it:",
            "#   " + json.dumps(inputs),
            "# The project's turbulence goes on top of each mean (turbulence_ref); wake advection and",
            "# meandering are left out (wfc_ros/tools/wake.py)."]
    sections = {"**": {**LAYOUT_SHARED, **(shared or {})}, "grid": {**grid, "group_ids": list(range(1, n_groups + 1))}}
    for g in range(n_groups):
        col = u[g * per:(g + 1) * per]
        sections[f"turbine_group_{g + 1}"] = {"group_id": g + 1, "n_turbines": per,
                                              "wind_mean_mps": round(float(col.mean()), 4),
                                              "wind_means_mps": [round(float(x), 4) for x in col]}
    doc = {("/**" if n == "**" else n): {"ros__parameters": p} for n, p in sections.items()}
    return "\n".join(head) + "\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110)


def recorded_inputs(path) -> dict:
    """The wake model's inputs recorded in a layout scenario's header (scenario_text)."""
    for line in Path(path).read_text().splitlines():
        t = line.lstrip("# ").strip()
        if t.startswith("{") and '"floris_version"' in t:
            return json.loads(t)
    raise ValueError(f"{path}: no wake model inputs recorded (not written by `wfc wake`)")
