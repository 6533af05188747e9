"""What the live view derives from the graph's topics, for channels no single topic carries:
the farm's delivered power against the droop requirement, and a group's rotor speeds against
their limits. Plain numbers in, plain dicts out (the view node sends them as JSON)."""
from __future__ import annotations

import numpy as np

FARM_RESPONSE_SCHEMA = {
    "type": "object", "title": "wfc_ros farm response",
    "properties": {
        "t_s": {"type": "number", "description": "sim time of the grid sample [s]"},
        "frequency_hz": {"type": "number"},
        "delta_f_hz": {"type": "number"},
        "required_mw": {"type": "number", "description": "-K_df delta_f W: the droop requirement (eq. 23-25)"},
        "delivered_mw": {"type": "number", "description": "sum of rating (P_e - P_MPPT) over every unit"},
        "groups": {"type": "integer", "description": "groups whose state the sums include"},
        "nadir_hz": {"type": "number", "description": "lowest frequency since a client first subscribed [Hz]"},
        "band_low_hz": {"type": "number", "description": "49.8 Hz: the lower line of the frequency plot"},
        "band_high_hz": {"type": "number", "description": "50.2 Hz: the upper line"},
    },
}
BAND_HZ = (49.8, 50.2)   # the lines of the frequency plot (the paper's Fig. 5 axis)
ROTOR_SPEED_SCHEMA = {
    "type": "object", "title": "wfc_ros group rotor speed",
    "properties": {k: {"type": "number"} for k in ("t_s", "omega_mean_pu", "omega_lowest_pu", "omega_highest_pu",
                                                   "omega_min_pu", "omega_max_pu")},
}


def group_power_mw(rated_power_mw: float, p_e_pu, p_mppt_pu) -> tuple[float, float]:
    """A group's (rating W [MW], support sum rating (P_e - P_MPPT) [MW]) from its state
    (rated_power_mw: one unit's rating, its turbines_per_unit DFIGs included)."""
    pe, pm = np.asarray(p_e_pu, float), np.asarray(p_mppt_pu, float)
    support = float(rated_power_mw) * float(np.sum(pe - pm)) if len(pe) == len(pm) else float("nan")
    return float(rated_power_mw) * len(pe), support


def farm_response(t_s: float, frequency_hz: float, delta_f_hz: float, kdf_pu_per_hz: float,
                  groups: dict, nadir_hz: float = float("nan")) -> dict:
    """groups: id -> (W [MW], support [MW]) of each group's latest state (group_power_mw)."""
    w = sum(g[0] for g in groups.values())
    return {"t_s": float(t_s), "frequency_hz": float(frequency_hz), "delta_f_hz": float(delta_f_hz),
            "required_mw": float(-kdf_pu_per_hz * delta_f_hz * w),
            "delivered_mw": float(sum(g[1] for g in groups.values())), "groups": len(groups),
            "nadir_hz": float(nadir_hz), "band_low_hz": BAND_HZ[0], "band_high_hz": BAND_HZ[1]}


RESPONSE_TOPIC = "/view/farm_response"


def rotor_speed_topic(group_id: int) -> str:
    return f"/view/group_{group_id}/rotor_speed"


def stamp_ns(msg) -> int:
    """A message's header stamp [ns] (any object with header.stamp.sec and .nanosec)."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _group_of(topic: str) -> int | None:
    parts = topic.split("/")   # /farm/group_<id>/state
    if len(parts) == 4 and parts[1] == "farm" and parts[2].startswith("group_") and parts[3] == "state":
        return int(parts[2].removeprefix("group_"))
    return None


def _everything(channel: str) -> bool:
    return True


class FarmView:
    """The derived channels' state: each group's latest (W, support), and the nadir so far.
    The live view and a bag's view_channels.mcap feed it the same messages in the same order
    (``derive``), so both show the same values."""

    def __init__(self, kdf_pu_per_hz: float):
        self.kdf = float(kdf_pu_per_hz)
        self.groups: dict = {}
        self.nadir_hz = float("inf")

    def on_group(self, gid: int, rated_power_mw: float, p_e_pu, p_mppt_pu) -> None:
        self.groups[gid] = group_power_mw(rated_power_mw, p_e_pu, p_mppt_pu)

    def on_grid(self, t_s: float, frequency_hz: float, delta_f_hz: float) -> dict:
        self.nadir_hz = min(self.nadir_hz, float(frequency_hz))
        return farm_response(t_s, frequency_hz, delta_f_hz, self.kdf, self.groups, self.nadir_hz)

    def uses(self, topic: str, wanted=_everything) -> bool:
        """Whether a message of ``topic`` feeds a derived channel that ``wanted(channel)``."""
        if topic == "/grid/state":
            return wanted(RESPONSE_TOPIC)
        g = _group_of(topic)
        return g is not None and (wanted(RESPONSE_TOPIC) or wanted(rotor_speed_topic(g)))

    def derive(self, topic: str, msg, wanted=_everything) -> list:
        """[(channel, payload, log time [ns])] that a decoded GridState or TurbineGroupState of
        ``topic`` gives the wanted channels: a grid sample gives the farm's response from each
        group's latest state; a group state updates it and gives that group's rotor speeds."""
        if not self.uses(topic, wanted):
            return []
        t_ns = stamp_ns(msg)
        if topic == "/grid/state":
            return [(RESPONSE_TOPIC, self.on_grid(t_ns * 1e-9, msg.frequency_hz, msg.delta_f_hz), t_ns)]
        g = _group_of(topic)
        self.on_group(g, msg.rated_power_mw, msg.p_e_pu, msg.p_mppt_pu)
        if not wanted(rotor_speed_topic(g)):
            return []
        return [(rotor_speed_topic(g), rotor_speed(t_ns * 1e-9, msg.omega_r_pu, msg.omega_min_pu, msg.omega_max_pu),
                 t_ns)]


def rotor_speed(t_s: float, omega_r_pu, omega_min_pu: float, omega_max_pu: float) -> dict:
    om = np.asarray(omega_r_pu, float)
    if not om.size:
        return {"t_s": float(t_s), "omega_min_pu": float(omega_min_pu), "omega_max_pu": float(omega_max_pu)}
    return {"t_s": float(t_s), "omega_mean_pu": float(om.mean()), "omega_lowest_pu": float(om.min()),
            "omega_highest_pu": float(om.max()), "omega_min_pu": float(omega_min_pu),
            "omega_max_pu": float(omega_max_pu)}
