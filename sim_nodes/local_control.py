"""A turbine group's local controller: MPPT or local droop, overridden by a fresh central
P_ref, with every command validated before it can reach the converter.

Local frequency response (the offset added to the MPPT or deloaded order):
- droop mode: frequency sensitive mode (RfG art. 15(2)(d)), dP = -K_df * delta_f beyond an
  adjustable deadband, with an insensitivity: the response moves only when delta_f has moved by
  more than it. Symmetric, so a load drop lowers the output too.
- MPPT mode: none, or with ``lfsm_o`` the limited frequency sensitive mode for over-frequency
  (RfG art. 13(2)): dP = -K_o (delta_f - threshold) above the threshold.
- the adaptive local droops of the literature, each the droop above with a per-unit gain
  (gain_scale; docs/plant.md cites each):
  - ``droop_underspeed``: GE-style under-speed protection, the response ramped out from full
    at ``underspeed_withdraw_pu`` to none at omega_min;
  - ``droop_variable``: the gain scaled by the unit's available power (pu of its rating), so
    that it follows the wind speed (the paper's ref. [9]);
  - ``droop_ke``: the gain proportional to the kinetic energy above omega_min,
    (omega^2 - omega_min^2) / (omega_ke_ref^2 - omega_min^2) (the paper's ref. [10]).

A command is used for control step k (time t_k) when its stamp is within
``command_timeout_s`` before t_k (and not in the future); otherwise the units fall back to
the local mode. NaN or infinite entries are rejected (that unit runs its local mode) and
entries outside [p_min, p_max] are clamped; both are counted.

The safety envelope holds whatever the command's source (the DDS build has no DDS-Security):
- a command stamped after the step being taken is refused, and does not displace the current one;
- a central P_ref moves at most ``p_rate_pu_per_s`` per second from the unit's previous order
  (the local mode's order when it ran its local mode; its electrical power if not given), and
  the order the unit applies over the step stays within that rate of the one it applied last
  (``rate_band``);
- below ``omega_min_pu`` a unit gets no support beyond its MPPT order (the rate limit ramps it
  back afterwards).
Each is counted (CommandCounters).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim_nodes.dfig import MODE_CENTRAL, MODE_DROOP, MODE_MPPT

LOCAL_MODES = {"mppt": MODE_MPPT, "droop": MODE_DROOP, "droop_underspeed": MODE_DROOP,
               "droop_variable": MODE_DROOP, "droop_ke": MODE_DROOP}
DROOP_MODES = tuple(m for m, code in LOCAL_MODES.items() if code == MODE_DROOP)


def droop_gain_scale(mode: str, omega_r_pu, p_avail_pu, omega_min_pu: float, underspeed_withdraw_pu: float,
                     ke_gain_omega_ref_pu: float):
    """The factor on K_df of each unit for a droop mode (module doc); 1 for plain droop."""
    if mode == "droop_underspeed":
        return np.clip((np.asarray(omega_r_pu, float) - omega_min_pu) / (underspeed_withdraw_pu - omega_min_pu),
                       0.0, 1.0)
    if mode == "droop_variable":
        return np.maximum(np.asarray(p_avail_pu, float), 0.0)
    if mode == "droop_ke":
        w = np.asarray(omega_r_pu, float)
        return np.maximum((w * w - omega_min_pu ** 2) / (ke_gain_omega_ref_pu ** 2 - omega_min_pu ** 2), 0.0)
    return 1.0


def droop_delta_p_pu(kdf_pu_per_hz: float, delta_f_hz: float) -> float:
    """Droop requirement per unit, sign as corrected in model-data.md: dP = -K_df * delta_f."""
    return -kdf_pu_per_hz * delta_f_hz


def beyond_deadband(delta_f_hz: float, deadband_hz: float) -> float:
    """The frequency deviation the response acts on: delta_f less the deadband, 0 inside it."""
    if abs(delta_f_hz) <= deadband_hz:
        return 0.0
    return delta_f_hz - deadband_hz if delta_f_hz > 0 else delta_f_hz + deadband_hz


def lfsm_o_delta_p_pu(kdf_o_pu_per_hz: float, threshold_hz: float, delta_f_hz: float) -> float:
    """LFSM-O: dP = -K_o (delta_f - threshold) above the threshold, 0 below."""
    return -kdf_o_pu_per_hz * max(delta_f_hz - threshold_hz, 0.0)


@dataclass
class CommandCounters:
    rejected: int = 0  # NaN / inf entries
    clamped: int = 0   # entries outside [p_min, p_max]
    stale: int = 0     # steps without a fresh command while one was expected
    wrong_shape: int = 0  # whole commands of the wrong length or group
    future: int = 0       # whole commands stamped after the step being taken
    rate_limited: int = 0  # entries moved back within the P_ref rate limit
    underspeed: int = 0   # entries held to MPPT below omega_min


@dataclass
class LocalControl:
    n_units: int
    local_mode: str = "mppt"
    kdf_pu_per_hz: float = 0.2
    p_min_pu: float = 0.1
    p_max_pu: float = 1.12
    command_timeout_s: float = 0.35
    fsm_deadband_hz: float = 0.0
    fsm_insensitivity_hz: float = 0.0
    lfsm_o: bool = False
    lfsm_o_threshold_hz: float = 0.2
    lfsm_o_kdf_pu_per_hz: float = 0.4
    p_rate_pu_per_s: float = float("inf")   # the envelope's P_ref rate limit
    omega_min_pu: float = 0.0                # below it: no support beyond MPPT
    underspeed_withdraw_pu: float = 0.75     # droop_underspeed: full response at and above it
    ke_gain_omega_ref_pu: float = 1.0        # droop_ke: the speed at which the gain is K_df
    dt_s: float = 0.1
    counters: CommandCounters = field(default_factory=CommandCounters)

    def __post_init__(self):
        self.check_mode(self.local_mode)
        self._cmd = None            # validated P_ref array
        self._cmd_valid = None      # bool mask: entry usable
        self._cmd_stamp = None      # [s]
        self.ever_commanded = False
        self._df_held = 0.0         # the deviation the droop last moved on (insensitivity)
        self._last_central = None   # P_ref applied last step per unit (NaN where local)

    def check_mode(self, mode: str) -> None:
        """ValueError unless ``mode`` is a local mode whose speeds lie above omega_min."""
        if mode not in LOCAL_MODES:
            raise ValueError(f"local mode must be one of {sorted(LOCAL_MODES)}, got {mode!r}")
        for m, name in (("droop_underspeed", "underspeed_withdraw_pu"), ("droop_ke", "ke_gain_omega_ref_pu")):
            if mode == m and not getattr(self, name) > self.omega_min_pu:
                raise ValueError(f"{m}: {name} ({getattr(self, name)}) must be above omega_min_pu ({self.omega_min_pu})")

    def accept_command(self, stamp_s: float, p_ref_pu, now_s: float | None = None) -> str | None:
        """Validate and store a central command. Returns a reason string if it was refused.
        ``now_s``: the time of the step being taken; a later stamp is refused."""
        if now_s is not None and stamp_s > now_s + 1e-6:
            self.counters.future += 1
            return f"stamped {stamp_s - now_s:.3f} s after the step being taken: refused"
        p = np.asarray(p_ref_pu, dtype=float)
        if p.shape != (self.n_units,):
            self.counters.wrong_shape += 1
            return f"expected {self.n_units} P_ref values, got {p.size}"
        finite = np.isfinite(p)
        self.counters.rejected += int((~finite).sum())
        safe = np.where(finite, p, 0.0)
        out = (safe < self.p_min_pu) | (safe > self.p_max_pu)
        self.counters.clamped += int((out & finite).sum())
        self._cmd = np.clip(safe, self.p_min_pu, self.p_max_pu)
        self._cmd_valid = finite
        self._cmd_stamp = float(stamp_s)
        self.ever_commanded = True
        return None if finite.all() else "non-finite P_ref entries rejected"

    def has_command_for(self, t_s: float) -> bool:
        return self._cmd_stamp is not None and abs(self._cmd_stamp - t_s) < 1e-6

    def orders(self, t_s: float, delta_f_hz: float, omega_r_pu=None, p_mppt_pu=None, p_e_pu=None,
               p_order_pu=None, p_avail_pu=None):
        """(mode, p_cmd, dp_droop) per unit for the step starting at t_s; with the units'
        rotor speed, MPPT order, electrical power, last applied order and available power,
        inside the safety envelope (module doc). An adaptive droop needs the speed (and
        droop_variable the available power)."""
        local = LOCAL_MODES[self.local_mode]
        mode = np.full(self.n_units, local, dtype=np.int8)
        p_cmd = np.zeros(self.n_units)
        fresh = (self._cmd_stamp is not None
                 and -1e-9 <= t_s - self._cmd_stamp <= self.command_timeout_s + 1e-9)
        if fresh:
            mode = np.where(self._cmd_valid, MODE_CENTRAL, local).astype(np.int8)
            p_cmd = self._cmd
            if p_e_pu is not None:
                p_cmd = self._envelope(p_cmd, mode == MODE_CENTRAL, omega_r_pu, p_mppt_pu,
                                       p_e_pu if p_order_pu is None else p_order_pu)
        elif self.ever_commanded:
            self.counters.stale += 1
        self._last_central = np.where(mode == MODE_CENTRAL, p_cmd, np.nan)
        return mode, p_cmd, self.local_response_pu(delta_f_hz) * self.gain_scale(omega_r_pu, p_avail_pu)

    def gain_scale(self, omega_r_pu=None, p_avail_pu=None) -> np.ndarray:
        """Each unit's factor on the droop gain: 1 but for the adaptive droops (module doc)."""
        needs = {"droop_underspeed": omega_r_pu, "droop_ke": omega_r_pu, "droop_variable": p_avail_pu}
        if self.local_mode in needs and needs[self.local_mode] is None:
            raise ValueError(f"local mode {self.local_mode}: the units' "
                             f"{'available power' if self.local_mode == 'droop_variable' else 'rotor speed'} is needed")
        return np.broadcast_to(droop_gain_scale(self.local_mode, omega_r_pu, p_avail_pu, self.omega_min_pu,
                                                self.underspeed_withdraw_pu, self.ke_gain_omega_ref_pu),
                               (self.n_units,)).astype(float)

    def rate_band(self, p_order_pu):
        """(low, high) an applied central order stays within over the next step: the rate limit
        about the order applied last (a central order that follows the unit's MPPT order moves
        within the step, and is held to this)."""
        step = self.p_rate_pu_per_s * self.dt_s
        p = np.asarray(p_order_pu, float)
        return p - step, p + step

    def _envelope(self, p_cmd, central, omega_r_pu, p_mppt_pu, p_base_pu):
        p = np.array(p_cmd, float)
        if omega_r_pu is not None and p_mppt_pu is not None:
            low = central & (np.asarray(omega_r_pu) < self.omega_min_pu) & (p > np.asarray(p_mppt_pu))
            self.counters.underspeed += int(low.sum())
            p = np.where(low, np.asarray(p_mppt_pu, float), p)
        last = self._last_central if self._last_central is not None else np.full(self.n_units, np.nan)
        base = np.where(np.isfinite(last), last, np.asarray(p_base_pu, float))
        limited = np.clip(p, *self.rate_band(base))
        self.counters.rate_limited += int((central & (np.abs(limited - p) > 1e-12)).sum())
        return np.where(central, np.clip(limited, self.p_min_pu, self.p_max_pu), p)

    def local_response_pu(self, delta_f_hz: float) -> float:
        """The local mode's frequency response offset per unit at delta_f (module doc)."""
        if self.local_mode in DROOP_MODES:
            df = beyond_deadband(delta_f_hz, self.fsm_deadband_hz)
            if abs(df - self._df_held) > self.fsm_insensitivity_hz or df == 0.0:
                self._df_held = df
            return droop_delta_p_pu(self.kdf_pu_per_hz, self._df_held)
        if self.lfsm_o:
            return lfsm_o_delta_p_pu(self.lfsm_o_kdf_pu_per_hz, self.lfsm_o_threshold_hz, delta_f_hz)
        return 0.0
