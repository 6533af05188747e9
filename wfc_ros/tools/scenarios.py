"""Scenario files: the paper's case installed with the package, reading one with overrides,
and the copy the MPC runs on."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

from sim_nodes.local_control import LOCAL_MODES
from sim_nodes.scenario import Scenario, scenario_from_sections
from wfc_ros.ros.params_file import read_params_file


# The plants `wfc paper` and `wfc table1` run the paper's case on: the values set on the
# scenario, a title and one line on what the plant is.
PLANTS = {
    "paper": {"set": {"speed_control": "static"}, "title": "the paper's plant",
              "what": "Section II: the local MPPT law orders P_MPPT(omega_r) on the MPPT curve, P_e follows "
                      "P_ref (eq. 8), droop adds to that order (eq. 24); `speed_control: static`"},
    "ge": {"set": {"speed_control": "ge"}, "title": "GE's speed controller",
           "what": "GE's published torque loop: a PI on omega_g - omega_ref(P_e), omega_ref lagged 5 s "
                   "(Miller, Price, Sanchez-Gasca 2003); `speed_control: ge`, every other scenario's default"},
}


# The farm policies a run can take: the groups' local modes (sim_nodes.local_control: MPPT,
# droop and the adaptive droops of the literature), the central MPC, and the MPC node's central
# baselines (FarmController policies other than the QP), which run on local droop's fallback.
LOCAL_POLICIES = tuple(LOCAL_MODES)
CENTRAL_BASELINES = ("available_power_order",)
RUN_POLICIES = (*LOCAL_POLICIES, "mpc", *CENTRAL_BASELINES)


def control_mode_of(policy: str) -> str:
    """The groups' local mode for a policy: its own, or droop beneath a central one."""
    return policy if policy in LOCAL_POLICIES else "droop"


def central_settings(policy: str, mpc_values: dict, model_source: str) -> tuple[dict, str]:
    """(the MPC node's values, the model source) a central policy runs with: a central
    baseline is the MPC node's allocation without its QP, so it takes no pre-run models."""
    if policy in CENTRAL_BASELINES:
        return {**mpc_values, "policy": policy}, "online"
    return dict(mpc_values), model_source


def default_scenario() -> Path:
    """The paper's case study, installed with the package (share/wfc_ros/config) or in the tree."""
    here = Path(__file__).resolve().parents[2] / "config" / "paper_case.yaml"
    if here.exists():
        return here
    return Path(sys.prefix) / "share" / "wfc_ros" / "config" / "paper_case.yaml"


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read and validate a scenario params file; ``overrides`` apply to every plant node
    that has the parameter (e.g. {'control_mode': 'droop', 'seed': 3})."""
    sections = read_params_file(path)
    if overrides:
        sections.setdefault("**", {})
        for k, v in overrides.items():
            sections["**"][k] = v
            for node in list(sections):
                if node != "**" and k in sections[node]:
                    sections[node][k] = v
    return scenario_from_sections(sections, str(path))


def mpc_scenario(sc: Scenario, kdf_pu_per_hz: float | None = None) -> Scenario:
    """Copy of the scenario with local droop as the fallback and lock-step commands."""
    sc = copy.deepcopy(sc)
    for g in sc.groups:
        g["control_mode"] = "droop"
        g["wait_for_command"] = True
        if kdf_pu_per_hz is not None:
            g["kdf_pu_per_hz"] = kdf_pu_per_hz
    return sc


def waits_for_identification(sc: Scenario) -> bool:
    """The MPC's wait_for_identification for a graph on this scenario: as fast as possible, a
    step waits for the identifier's models due by then; in real time the loop waits for no one."""
    return not sc.grid.get("real_time", False)


EVENT_TIMES = ("load_step_time_s", "andes_trip_time_s", "andes_line_trip_time_s")   # grid values that are times


def with_warmup(sc: Scenario, warmup_s: float) -> Scenario:
    """Copy of the scenario with ``warmup_s`` of simulated time before it: every event and the
    end come that much later (a run until stopped stays so). The identifier learns the plant
    over the warm-up, as it would on a farm before any event."""
    if not warmup_s >= 0.0:
        raise ValueError(f"warmup_s must be >= 0, got {warmup_s!r}")
    sc = copy.deepcopy(sc)
    for k in EVENT_TIMES:
        if k in sc.grid:
            sc.grid[k] = float(sc.grid[k]) + warmup_s
    if sc.grid["duration_s"] > 0:
        sc.grid["duration_s"] = float(sc.grid["duration_s"]) + warmup_s
    return sc
