"""What the plant nodes take from DDS: a group's tick (its step clock), the grid's group states.

Which /grid/state samples a turbine group takes as its tick:

Any writer on /grid/state reaches the group (the DDS build has no DDS-Security), so a sample
is taken only when it is plausible and in sequence:
- a frequency that is not finite, beyond ``max_abs_delta_f_hz``, or whose fields disagree
  (frequency_hz - f_ref_hz != delta_f_hz) is ignored;
- a step before the current one, or a second sample for the current one, is ignored (the
  first one counts);
- the next step (current + 1) is taken: the grid moved on before this step's command;
- a step further ahead is held, and taken only when the following sample confirms it (its
  step is one more): a single sample from the future cannot move the plant's clock.

The grid integrates the groups' power: a group state with a non-finite power, for another
group, or older than the one it holds is not used (``group_state_problem``). After its last
step it ends once its readers have caught up (``EndWait``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

JOIN, TAKE, NEXT, RESYNC, IGNORE = "join", "take", "next", "resync", "ignore"


@dataclass
class TickGate:
    max_abs_delta_f_hz: float = 5.0
    held_jump: int | None = None                       # a step ahead, waiting for its successor
    ignored: dict = field(default_factory=dict)        # reason -> count
    last_reason: str = ""

    def decide(self, k: int, k_now: int | None, have_tick: bool, frequency_hz: float, f_ref_hz: float,
               delta_f_hz: float) -> tuple[str, str]:
        """(action, reason) for the sample of step k, the group being at k_now with (or without)
        a tick of k_now waiting to be taken."""
        if not all(math.isfinite(x) for x in (frequency_hz, f_ref_hz, delta_f_hz)):
            return self._ignore("non-finite frequency")
        if abs(delta_f_hz) > self.max_abs_delta_f_hz:
            return self._ignore(f"|delta_f| {abs(delta_f_hz):.3g} Hz > {self.max_abs_delta_f_hz:g} Hz")
        if f_ref_hz > 0 and abs(frequency_hz - f_ref_hz - delta_f_hz) > 1e-6:
            return self._ignore("frequency_hz - f_ref_hz disagrees with delta_f_hz")
        if k_now is None:
            return JOIN, ""
        if k < k_now or (k == k_now and have_tick):
            return self._ignore("old or duplicated step")
        if k == k_now:
            self.held_jump = None
            return TAKE, ""
        if k == k_now + 1:
            self.held_jump = None
            return NEXT, ""
        if self.held_jump is not None and k == self.held_jump + 1:
            self.held_jump = None
            return RESYNC, ""
        self.held_jump = k
        return self._ignore("ahead of the plant: held until the next sample confirms it")

    def _ignore(self, why: str) -> tuple[str, str]:
        self.ignored[why] = self.ignored.get(why, 0) + 1
        self.last_reason = why
        return IGNORE, why


@dataclass
class EndWait:
    """When the grid may end after its last step: once its readers have been caught up (every
    reliable reader acknowledged every sample, and enough of them) for ``linger_s``, or at the
    latest ``max_s`` after the last step. A reader killed late stays matched, unacknowledged,
    until its DDS lease ends; its restarted successor is sent the history only while the writer
    lives, so ending earlier would lose the run's end from a restarted recorder's bag."""
    finished: float
    max_s: float
    linger_s: float = 0.5
    since: float | None = None     # caught up since

    def decide(self, now: float, caught_up: bool) -> str:
        """'wait', 'done' (caught up for linger_s) or 'timeout' (max_s passed first)."""
        if not caught_up:
            self.since = None
        elif self.since is None:
            self.since = now
        if self.since is not None and now - self.since > self.linger_s:
            return "done"
        return "timeout" if now - self.finished > self.max_s else "wait"


def group_state_problem(gid: int, msg_group_id: int, p_e_pu, p_e_mean_pu, stamp_ns: int,
                        held_stamp_ns: int | None) -> str:
    """Why the grid must not use this state of group gid ('' = usable)."""
    if msg_group_id != gid:
        return f"group_id {msg_group_id} on group {gid}'s topic"
    if not (np.all(np.isfinite(p_e_pu)) and np.all(np.isfinite(p_e_mean_pu))) or len(p_e_mean_pu) == 0:
        return "non-finite or missing power"
    if held_stamp_ns is not None and stamp_ns < held_stamp_ns:
        return "older than the state held"
    return ""


@dataclass
class WriterCount:
    """How many writers a P_ref topic has, each diagnostics period. Two sources seen in the
    period count at once; a second publisher only once it has lasted ``periods`` periods, longer
    than a DDS lease (a killed MPC's writer lingers until its participant's lease runs out, 5 s
    with config/fastdds.xml, while its restarted successor already publishes)."""
    periods: int = 6
    run: int = 0          # consecutive periods with more than one publisher

    def update(self, publishers: int, sources: set) -> int:
        self.run = self.run + 1 if publishers > 1 else 0
        if len(sources) > 1 or self.run >= self.periods:
            return max(publishers, len(sources))
        return min(publishers, 1)
