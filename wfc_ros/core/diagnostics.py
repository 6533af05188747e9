"""Node health as ROS users read it (diagnostic_msgs/DiagnosticStatus levels), without rclpy.

Each node reports one status per component every second on /diagnostics
(diagnostic_msgs/DiagnosticArray), named ``<node>: <component>`` as diagnostic_updater does.
The level rules used throughout the graph:

Levels follow what an operator must do:
- OK:    the component does its job, or is in a designed state that says so in its message
         (the warm-up: no model yet and the droop allocation, a first window being collected;
         a candidate model no better than the current one, kept and counted).
- WARN:  degraded operation that needs watching: rejected inputs, a model refused as unfit
         for control, fallbacks other than the
         warm-up's, a model older than its limit, an inactive controller.
- ERROR: someone must act: no usable model after the warm-up limit, a fallback in every step of a
         period for another reason than the warm-up, a start-up that timed out. The first
         period a controller commands in is partial (it catches up with the plant after a
         start or restart): a fallback in every step there is WARN.
- STALE: its input stopped arriving (no sample for longer than the node's timeout).

The rules are pure functions of counters and ages, so they are tested without DDS.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


@dataclass
class Status:
    level: int
    message: str
    values: dict = field(default_factory=dict)

    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]


class PeriodCounter:
    """A cumulative count and how much it grew since the last diagnostics period."""

    def __init__(self):
        self.total = 0
        self._seen = 0
        self.last_reason = ""

    def add(self, n: int = 1, reason: str = "") -> None:
        self.total += n
        if reason:
            self.last_reason = reason

    def take(self) -> int:
        new, self._seen = self.total - self._seen, self.total
        return new


class Increase:
    """How much counts kept elsewhere (the core's counters) grew since the last call."""

    def __init__(self):
        self._seen: dict = {}

    def take(self, **counts) -> dict:
        new = {k: v - self._seen.get(k, 0) for k, v in counts.items()}
        self._seen.update(counts)
        return new


def input_status(what: str, age_s: float | None, timeout_s: float, rejected: int = 0,
                 last_reason: str = "", **values) -> Status:
    """A stream input: STALE after ``timeout_s`` without a sample, WARN if samples were refused."""
    values = {"age_s": "never" if age_s is None else f"{age_s:.2f}", "rejected_in_period": rejected, **values}
    if age_s is None:
        return Status(STALE, f"no {what} received yet", values)
    if age_s > timeout_s:
        return Status(STALE, f"no {what} for {age_s:.1f} s (timeout {timeout_s:g} s)", values)
    if rejected:
        return Status(WARN, f"{rejected} {what} sample(s) rejected in the last period: {last_reason}", values)
    return Status(OK, f"{what} arriving", values)


class StepPeriod:
    """The controller's steps over one diagnostics period."""

    def __init__(self):
        self.steps = self.fallbacks = self.saturated = 0
        self.reasons: set = set()
        self.step_s: list = []

    def add(self, result, step_s: float) -> None:
        """One step's MpcResult (fallback reason, saturation) and its duration."""
        self.steps += 1
        self.fallbacks += bool(result.fallback)
        self.saturated += bool(result.saturated)
        self.step_s.append(step_s)
        if result.fallback:
            self.reasons.add(result.fallback.split(":")[0])

    def status(self, active: bool, state_label: str, warming_up: bool = False, first: bool = False,
               **values) -> "Status":
        ms = np.array(self.step_s) * 1e3
        return controller_status(active, state_label, self.steps, self.fallbacks, self.reasons, self.saturated,
                                 warming_up, first, **values, step_time_median_ms=f"{np.median(ms):.2f}" if ms.size else "-",
                                 step_time_max_ms=f"{ms.max():.2f}" if ms.size else "-")


def controller_status(active: bool, state_label: str, steps: int, fallbacks: int, reasons: set,
                      saturated: int, warming_up: bool = False, first: bool = False, **values) -> Status:
    """The central MPC over one diagnostics period; ``warming_up``: within the warm-up limit
    and without every model (model_status); ``first``: the first period with steps since the
    process started."""
    values = {"lifecycle_state": state_label, "steps_in_period": steps, "fallbacks_in_period": fallbacks,
              "saturated_in_period": saturated, **values}
    if not active:
        return Status(WARN, f"{state_label}: not commanding; the turbines use their local mode "
                            "after the P_ref timeout", values)
    if steps and fallbacks == steps and warming_up and all(r.startswith("no model") for r in reasons):
        return Status(OK, "warm-up: no model yet, droop allocation in every step until the identification "
                          "node publishes one (designed)", values)
    if steps and fallbacks == steps and first:
        return Status(WARN, f"droop fallback in every step since the first command ({steps}; catching up with "
                            f"the plant): {', '.join(sorted(reasons))}", values)
    if steps and fallbacks == steps:
        return Status(ERROR, f"droop fallback in every step: {', '.join(sorted(reasons))}", values)
    if fallbacks:
        return Status(WARN, f"droop fallback in {fallbacks} of {steps} steps: {', '.join(sorted(reasons))}", values)
    if saturated:
        return Status(WARN, f"P bounds could not deliver the droop requirement in {saturated} steps", values)
    if not steps:
        return Status(OK, "active, waiting for frequency samples", values)
    return Status(OK, f"active, {steps} steps solved", values)


def model_status(has_model: bool, age_s: float | None, max_age_s: float, rejected: int = 0,
                 last_reason: str = "", waited_s: float | None = None, warmup_limit_s: float = float("inf"),
                 **values) -> Status:
    """A group's model as the MPC sees it; ``waited_s``: time since the first step without one;
    ``rejected``: models refused in this period (unreadable, or unfit for control)."""
    values = {"model_age_s": "none" if age_s is None else f"{age_s:.1f}", **values}
    if not has_model:
        if waited_s is not None and waited_s > warmup_limit_s:
            return Status(ERROR, f"no usable model after {waited_s:.0f} s (warm-up limit {warmup_limit_s:g} s): "
                                 "this group gets its local droop share"
                                 + (f"; last refused: {last_reason}" if last_reason else
                                    "; is the identification node running?"), values)
        if rejected:
            return Status(WARN, f"{rejected} model(s) refused: {last_reason}; no model yet, this group gets its "
                                "local droop share", values)
        return Status(OK, "warm-up: no model yet, this group gets its local droop share until the "
                          "identification node publishes one (designed)", values)
    if rejected:
        return Status(WARN, f"{rejected} model(s) refused, the previous one kept: {last_reason}", values)
    if age_s is not None and age_s > max_age_s:
        return Status(WARN, f"model is {age_s:.0f} s old (limit {max_age_s:g} s)", values)
    return Status(OK, "model in use", values)


def identification_status(has_model: bool, samples: int, min_samples: int, waited_s: float,
                          warmup_limit_s: float, new_rejected: int, new_unfit: int, reason: str,
                          age_s: float | None, timeout_s: float, **values) -> Status:
    """One group of the identification node: STALE without states; WARN for refused samples or
    a candidate unfit for control; without a model, the warm-up (OK) until ``warmup_limit_s`` of
    good samples, then ERROR; a candidate no better than the model in use is OK (counted)."""
    if age_s is not None and age_s > timeout_s:
        return Status(STALE, f"no state for {age_s:.1f} s", values)
    if new_rejected:
        return Status(WARN, f"{new_rejected} sample(s) rejected in the last period", values)
    if new_unfit:
        return Status(WARN, f"{new_unfit} candidate(s) unfit for control refused: {reason}", values)
    if not has_model:
        if waited_s > warmup_limit_s:
            return Status(ERROR, f"no usable model after {waited_s:.0f} s of samples (warm-up limit "
                                 f"{warmup_limit_s:g} s): {reason}", values)
        return Status(OK, f"warm-up: collecting the first window ({samples} of {min_samples} samples; designed)",
                      values)
    return Status(OK, "model published", values)
