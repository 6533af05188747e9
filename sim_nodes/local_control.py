"""A turbine group's local controller: MPPT or local droop, overridden by a fresh central
P_ref, with every command validated before it can reach the converter.

Local frequency response (the offset added to the MPPT or deloaded order):
- droop mode: frequency sensitive mode (RfG art. 15(2)(d)), dP = -K_df * delta_f beyond an
  adjustable deadband, with an insensitivity: the response moves only when delta_f has moved by
  more than it. Symmetric, so a load drop lowers the output too.
- MPPT mode: none, or with ``lfsm_o`` the limited frequency sensitive mode for over-frequency
  (RfG art. 13(2)): dP = -K_o (delta_f - threshold) above the threshold.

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

LOCAL_MODES = {"mppt": MODE_MPPT, "droop": MODE_DROOP}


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
    dt_s: float = 0.1
    counters: CommandCounters = field(default_factory=CommandCounters)

    def __post_init__(self):
        if self.local_mode not in LOCAL_MODES:
            raise ValueError(f"local mode must be one of {sorted(LOCAL_MODES)}, got {self.local_mode!r}")
        self._cmd = None            # validated P_ref array
        self._cmd_valid = None      # bool mask: entry usable
        self._cmd_stamp = None      # [s]
        self.ever_commanded = False
        self._df_held = 0.0         # the deviation the droop last moved on (insensitivity)
        self._last_central = None   # P_ref applied last step per unit (NaN where local)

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
               p_order_pu=None):
        """(mode, p_cmd, dp_droop) per unit for the step starting at t_s; with the units'
        rotor speed, MPPT order, electrical power and last applied order, inside the safety
        envelope (module doc)."""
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
        return mode, p_cmd, np.full(self.n_units, self.local_response_pu(delta_f_hz))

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
        if self.local_mode == "droop":
            df = beyond_deadband(delta_f_hz, self.fsm_deadband_hz)
            if abs(df - self._df_held) > self.fsm_insensitivity_hz or df == 0.0:
                self._df_held = df
            return droop_delta_p_pu(self.kdf_pu_per_hz, self._df_held)
        if self.lfsm_o:
            return lfsm_o_delta_p_pu(self.lfsm_o_kdf_pu_per_hz, self.lfsm_o_threshold_hz, delta_f_hz)
        return 0.0
