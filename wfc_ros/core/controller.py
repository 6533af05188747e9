"""The farm controller: one engine behind the MPC node and the in-process closed loop.

Per step k it needs the grid's frequency sample (the tick) and every group's state of step k.
It lays the groups' units out for the QP (wfc_ros.core.mpc.FarmMpc), dispatches the policy
(mpc | droop | mppt), gives up on a step whose states are older than ``stale_after_s``
(droop allocation, flagged), hands new models to the QP between steps (not in the way of
a tick), and solves once on the first measurements so that the first real step starts warm.
numpy only; no rclpy.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from wfc_ros.core import diagnostics as dg
from wfc_ros.core import models as model_kinds
from wfc_ros.core.mpc import MPC_PARAMS, FarmMpc, MpcResult
from wfc_ros.core.params import DT_S, Param, group_ids_param, spec

# States and ticks kept behind the newest: a replayed bag arrives in bursts in which ticks
# run ahead of states by tens of steps (a window of 8 lost the first steps of a replay).
KEEP_STEPS = 50

CONTROLLER_PARAMS = spec((
    DT_S,
    group_ids_param("turbine groups to allocate"),
    Param("policy", "mpc", "", "farm policy: mpc (QP), droop (each unit -K_df delta_f), mppt (P_ref = P_MPPT), available_power_order (the farm's requirement given unit by unit in the order of available power, each up to its headroom)", "paper IV.B; available_power_order: the paper's ref. [11]", choices=("mpc", "droop", "mppt", "available_power_order")),
    Param("model_warmup_s", 60.0, "s", "sim time from the first step during which a group without a model is the designed warm-up (OK, its local droop share); after it, ERROR", "issue 32: the identification node's first window (min_samples 450 at 0.1 s) with margin", lo=0.0),
    Param("kdf_pu_per_hz", 0.2, "pu/Hz", "droop requirement K_df, per unit of each unit's rating", "paper IV.B", lo=0.0, hi=5.0),
    Param("stale_after_s", 0.35, "s", "a group state older than this (sim time) at the tick is stale: fallback", "our choice (3 steps)", lo=0.0),
    Param("p_rate_pu_per_s", 0.45, "pu/s", "P_ref rate limit used by the QP (the converter's)", "GE 2003", lo=0.0, lo_open=True),
    Param("max_abs_delta_f_hz", 5.0, "Hz", "a frequency deviation beyond this is rejected as a bad measurement", "our choice (10 % of 50 Hz)", lo=0.0, lo_open=True),
    Param("p_ref_upper_bound", "p_avail", "", "upper bound of the P_ref of a unit that holds a reserve: p_avail (its published available power, issue 14); p_max (research, experiments/headroom_bound: its converter limit only, to show what the available-power bound costs; the droop requirement is still taken on the deloaded order); p_avail_then_p_max (p_avail, and p_max on the blocks whose requirement the reserve cannot deliver: kinetic energy beyond the reserve, as local droop draws it; flagged saturated)", "issue 14; docs/results.md; experiments/headroom_bound", choices=("p_avail", "p_max", "p_avail_then_p_max")),
    Param("model_apply_delay_s", 2.0, "s", "a model of the sample at t_j reaches the QP after the step at t_j + this: the same step through DDS and in-process, whenever it arrived before (one that comes later is used from the next step and counted as late)", "our choice: 20 lock-step steps cover an ARX selection (about 18 ms) ten times over; a model changes over minutes", lo=0.1),
    Param("wait_for_identification", False, "", "lock-step runs: take step k only once the identification node has processed every group's states up to k - 1 - model_apply_delay_s and every model it published of them is in (/identification/progress), so a run as fast as possible does not depend on how fast the identifier is; never in real time", "issue 31: the graph equals in-process with online models"),
    Param("underspeed_band_pu", 0.05, "pu", "a unit whose rotor is within this of omega_min has its P_ref headroom above its baseline scaled by (omega - omega_min) / band, to none at omega_min: the allocation asks support of the rotors that have kinetic energy to give, and none of those at their under-speed protection (where the plant withdraws it at once); 0: off", "GE WindINERTIA's under-speed withdrawal, as a bound (issue 33; docs/mpc.md)", lo=0.0, hi=0.5),
    Param("model_max_spectral_radius", 1.005, "", "a model whose A has an eigenvalue larger than this in modulus is rejected before it reaches the QP: every model the QP runs on is stable (an SDMD lift's constant observable has eigenvalue 1)", "wfc_ros.core.models.RHO_MAX, the identification's own limit; issue 32", lo=1.0),
), MPC_PARAMS)

# settings an operator may change while the controller runs (from the next step)
RUNTIME_SETTINGS = ("policy", "kdf_pu_per_hz", "stale_after_s", "time_budget_s")

# The MPC node's parameters: the controller's and those of its ROS side.
MPC_NODE_RUNTIME_PARAMS = {*RUNTIME_SETTINGS, "frequency_timeout_s", "model_max_age_s"}

MPC_NODE_PARAMS = spec(CONTROLLER_PARAMS.values(), (
    Param("autostart", False, "", "configure and activate at start-up (false: wait for a lifecycle manager)", "ROS 2 managed nodes"),
    Param("identification_wait_s", 0.5, "s", "wait_for_identification: wall time a step waits for the identifier before it is taken without (counted; the next progress resumes the wait)", "our choice: below the groups' command_wait_s (1 s), so they keep the central P_ref", lo=0.0, lo_open=True),
    Param("model_wait_s", 1.0, "s", "wall time to wait for every model before joining the grid's tick (droop allocation for the groups still without one)", "our choice: transient-local models arrive within a writer heartbeat, 100 ms with config/fastdds.xml", lo=0.0),
    Param("initial_model_files", [""], "", "model JSON per group (group_ids order), used from configure until the identification node's arrive; [''] = none. A restarted MPC commands without waiting for DDS to re-deliver them", "`wfc up` sets the pre-run models"),
    Param("frequency_timeout_s", 1.0, "s", "wall time without a frequency sample before the input is reported STALE", "our choice (10 steps)", lo=0.0, lo_open=True),
    Param("model_max_age_s", 300.0, "s", "a model older than this (sim time since its newest sample) is reported WARN", "our choice (half the 10 min window)", lo=0.0, lo_open=True),
    Param("thread_priority", 50, "", "SCHED_FIFO priority of the node process (executor: callbacks and the QP step; middleware threads); 0 = normal scheduling; refused without CAP_SYS_NICE or an rtprio limit: a warning, normal scheduling", "ros2_control controller_manager (same name and default)", lo=0, hi=99),
))


@dataclass
class GroupState:
    """One group's measurement at t_k: per-unit arrays, and the units' limits."""
    omega_r_pu: np.ndarray
    wind_speed_mps: np.ndarray
    p_mppt_pu: np.ndarray
    p_ref_pu: np.ndarray
    rated_power_mw: float
    p_min_pu: float
    p_max_pu: float
    omega_min_pu: float
    omega_max_pu: float
    p_avail_pu: np.ndarray | None = None    # available power and deloaded order (None: not published)
    p_deload_pu: np.ndarray | None = None
    inertia_s: float = 0.0                  # H of one unit, turbine and generator [s]; 0: not known

    @property
    def n_units(self) -> int:
        return len(self.omega_r_pu)


@dataclass
class Step:
    """What the controller commanded for step k."""
    k: int
    policy: str
    kdf_pu_per_hz: float
    delta_f_hz: float
    result: MpcResult
    p_ref_pu: dict            # group id -> P_ref array of its units
    t0: float                 # perf_counter() when the step began
    stale_groups: list = field(default_factory=list)
    stamp: object = None      # the tick's stamp, as given to add_tick
    droop_share_groups: list = field(default_factory=list)   # groups without a usable model, on their droop share
    models_accepted: int = 0  # since start
    models_rejected: int = 0
    last_model_rejection: str = ""


# /mpc/status, field by field (msg_schemas/msg/MpcStatus.msg): what the node publishes for a step
# and the in-process loop records, from one definition
STATUS_FIELDS = ("step", "policy", "kdf_pu_per_hz", "delta_f_hz", "solver_status", "iterations",
                 "solve_time_s", "step_time_s", "objective", "droop_tracking_error_pu", "fallback",
                 "fallback_reason", "saturated", "units", "cost_omega", "cost_move", "cost_dev", "cost_slack",
                 "groups_on_droop_share", "models_accepted", "models_rejected", "last_model_rejection")


def step_status(step: Step, step_time_s: float) -> dict:
    """A step's /mpc/status fields."""
    res = step.result
    c = res.cost_terms
    return {"step": step.k, "policy": step.policy, "kdf_pu_per_hz": step.kdf_pu_per_hz, "delta_f_hz": step.delta_f_hz,
            "solver_status": res.status, "iterations": res.iterations, "solve_time_s": res.solve_s,
            "step_time_s": step_time_s, "objective": res.objective, "droop_tracking_error_pu": res.tracking_error_pu,
            "fallback": bool(res.fallback), "fallback_reason": res.fallback, "saturated": res.saturated,
            "units": len(res.p_ref_pu), "cost_omega": c["omega"], "cost_move": c["move"], "cost_dev": c["dev"],
            "cost_slack": c["slack"], "groups_on_droop_share": list(step.droop_share_groups),
            "models_accepted": step.models_accepted, "models_rejected": step.models_rejected,
            "last_model_rejection": step.last_model_rejection}


def model_problem(models, dt_s: float, max_spectral_radius: float) -> str:
    """Why these models (one per group, or one per unit) must not reach the QP ('' = usable)."""
    for m in models:
        if abs(m.dt_s - dt_s) > 1e-9:
            return f"model step {m.dt_s:g} s is not the controller's {dt_s:g} s"
        if not (np.isfinite(m.A).all() and np.isfinite(m.B).all()):
            return "A or B is not finite"
        rho = model_kinds.spectral_radius(m)
        if not rho <= max_spectral_radius:
            return f"unstable A: spectral radius {rho:.4g} > model_max_spectral_radius {max_spectral_radius:g}"
    return ""


def _group_refusal(whys: list) -> str:
    """Why a group's model(s) are refused as a whole ('' = some usable): its one model's
    reason, or every unit model's refused (whys: one reason per model, '' = usable)."""
    if len(whys) == 1 or not all(whys):
        return whys[0] if len(whys) == 1 else ""
    return f"all {len(whys)} unit models refused: unit 0 {whys[0]}"


def _alpha_of(models) -> str:
    """The alpha of a group's first model in the QP, for diagnostics ('-' without one)."""
    m = next((m for m in models or () if m is not None), None)
    return f"{m.header()['alpha']:.4g}" if m is not None else "-"


def state_problem(state: "GroupState") -> str:
    """Why a group state must not be used ('' = usable)."""
    n = len(state.omega_r_pu)
    arrays = (state.omega_r_pu, state.wind_speed_mps, state.p_mppt_pu, state.p_ref_pu)
    if n == 0 or any(len(a) != n for a in arrays):
        return "empty or ragged arrays"
    if not all(np.isfinite(a).all() for a in arrays):
        return "non-finite values"
    return ""


def check_tick(frequency_hz: float, f_ref_hz: float, delta_f_hz: float, k: int, last_k: int | None,
               pending, max_abs_df: float, newest_state_k: int | None = None) -> str:
    """Why a frequency sample for step k must not be used ('' = usable). The grid sends step
    k once it has the groups' states of step k, so a sample more than one step ahead of the
    newest state received is not the plant's."""
    df = delta_f_hz
    if not all(math.isfinite(x) for x in (df, frequency_hz, f_ref_hz)):
        return "non-finite frequency"
    if abs(df) > max_abs_df:
        return f"|delta_f| {abs(df):.3g} Hz > {max_abs_df:g} Hz"
    if f_ref_hz > 0 and abs(frequency_hz - f_ref_hz - df) > 1e-6:
        return (f"inconsistent: frequency_hz - f_ref_hz = {frequency_hz - f_ref_hz:.6g} Hz "
                f"but delta_f_hz = {df:.6g} Hz")
    if last_k is not None and k <= last_k:
        return f"step {k} is not after the last step taken ({last_k}): duplicated or out of order"
    if k in pending:
        return f"step {k} received twice: duplicated"
    if newest_state_k is not None and k > newest_state_k + 1:
        return f"step {k} is ahead of the newest group state (step {newest_state_k}): not the plant's"
    return ""


class FarmController:
    def __init__(self, values: dict, log: Callable[[str], None] = lambda s: None):
        self.v = dict(values)
        self.gids = list(values["group_ids"])
        self.log = log
        self.models: dict[int, list] = {}   # group -> the model(s) in the QP: one, or one per unit
        self.pending: dict = {}       # group -> [(step it reaches the QP, stamp_s, models)] in arrival order
        self.models_accepted, self.models_rejected, self.last_model_rejection = 0, 0, ""
        self.models_late = 0          # models that came after the step they were due at
        self.accepted: list = []      # (group, stamp_s, each model's 10 s response to more P_ref) as taken
        self.states: dict[int, dict[int, GroupState]] = {g: {} for g in self.gids}
        self.ticks: dict[int, float] = {}              # step -> delta_f [Hz]
        self.mpc: FarmMpc | None = None
        self.layout = None            # [(gid, n_units)] the FarmMpc was built for
        self.unit_index: dict[int, list[int]] = {}
        self.last_k: int | None = None
        self.first_k: int | None = None   # the first step taken (the warm-up's clock)
        self.period_reported = False       # a diagnostics period with steps was reported
        self.warmed = False
        self.stale_groups: list = []
        # for diagnostics: refusals, model stamps, and the steps of the current period
        self.rejected_ticks = dg.PeriodCounter()
        self.rejected_models = {g: dg.PeriodCounter() for g in self.gids}
        self.rejected_states = {g: dg.PeriodCounter() for g in self.gids}
        self.skipped_steps = dg.PeriodCounter()
        self.model_stamp_s: dict[int, float] = {}
        self.period = dg.StepPeriod()
        # wait_for_identification: the identifier's progress, the newest model stamp received
        # per group [ns], the step held for it, and the waits given up (identification_wait_s)
        self.ident_progress: tuple | None = None
        self.model_received_ns: dict[int, int] = {}
        self.held: tuple | None = None     # (step, since: time.monotonic())
        self.ident_wait_released = False
        self.ident_waits_timed_out = 0

    # -- settings ------------------------------------------------------------------------
    def set_settings(self, **new) -> None:
        """Run-time settings (RUNTIME_SETTINGS); they take effect at the next step."""
        unknown = set(new) - set(RUNTIME_SETTINGS)
        if unknown:
            raise ValueError(f"not run-time settings: {sorted(unknown)}")
        self.v.update(new)
        if "time_budget_s" in new and self.mpc is not None:
            self.mpc.set_time_budget(new["time_budget_s"])

    # -- inputs --------------------------------------------------------------------------
    def groups_without_model(self) -> list:
        """The groups with no model in the QP and none due to reach it."""
        return [g for g in self.gids if g not in self.models and g not in self.pending]

    def has_all_models(self) -> bool:
        return not self.groups_without_model()

    @property
    def held_k(self) -> int | None:
        """The step held for the identifier (wait_for_identification), or None."""
        return self.held[0] if self.held else None

    def model_arrived(self, gid: int, stamp_ns: int) -> None:
        """A model message of the group came (whether it is then taken or refused)."""
        self.model_received_ns[gid] = max(int(stamp_ns), self.model_received_ns.get(gid, -1))

    def add_ident_progress(self, stamp_ns: int | None, newest_model_ns: dict) -> None:
        """The identifier's progress (FarmIdentifier.progress: /identification/progress)."""
        self.ident_progress = (stamp_ns, {int(g): int(n) for g, n in newest_model_ns.items()})
        self.ident_wait_released = False

    def release_ident_wait(self) -> None:
        """Take the held step without the identifier (identification_wait_s passed)."""
        self.ident_wait_released = True
        self.ident_waits_timed_out += 1

    def release_if_held_over(self, wait_s: float) -> int | None:
        """The held step, released, if it has waited longer than wait_s of wall time."""
        if self.held is None or time.monotonic() - self.held[1] <= wait_s:
            return None
        k = self.held[0]
        self.release_ident_wait()
        return k

    def _models_known(self, k: int) -> bool:
        """wait_for_identification: every model due before step k is in."""
        v = self.v
        if not v["wait_for_identification"] or self.ident_wait_released:
            return True
        dt_ns = round(v["dt_s"] * 1e9)
        need_ns = (k - 1 - round(v["model_apply_delay_s"] / v["dt_s"])) * dt_ns
        if need_ns < 0:
            return True
        if self.ident_progress is None or self.ident_progress[0] is None or self.ident_progress[0] < need_ns:
            return False
        return all(self.model_received_ns.get(g, -1) >= n for g, n in self.ident_progress[1].items() if n >= 0)

    def add_model(self, gid: int, models, stamp_s: float = 0.0) -> str:
        """A group's new model (or one per unit; ``stamp_s``: its newest sample). It must be fit
        for control (model_problem, then models.unfit_for_control with the group's inertia once
        a state has given it); a refused one never reaches the QP, the previous model stays, and
        without one the group gets its local droop share. Before the first step a model reaches
        the QP at once; later, a model of the sample at t_j after the step at t_j +
        model_apply_delay_s is out, whenever it arrived by then: the same step through DDS and
        in-process. Each model keeps its own step: a newer one that came before an older one's
        step does not hold the older one back. Returns why it was refused ('' = taken)."""
        models = list(models) if isinstance(models, (list, tuple)) else [models]
        whys = [model_problem([m], self.v["dt_s"], self.v["model_max_spectral_radius"]) or self._unfit(gid, [m])
                for m in models]
        why = _group_refusal(whys)
        if why:
            self.reject_model(gid, why)
            return why
        models = self._keep_unit_models(gid, models, whys, self.models.get(gid))
        self.models_accepted += 1
        self.accepted.append((gid, float(stamp_s), [model_kinds.response_at(m) for m in models if m is not None]))
        due = round((stamp_s + self.v["model_apply_delay_s"]) / self.v["dt_s"])
        if self.last_k is not None and due < self.last_k:
            self.models_late += 1      # it came after its step: used from the next one
        self.pending.setdefault(gid, []).append((due, float(stamp_s), models))
        if self.last_k is None:
            self.apply_models()
        return ""

    def _keep_unit_models(self, gid: int, models: list, whys: list, previous) -> list:
        """One model per unit, some refused (whys): each refused unit keeps its model of
        ``previous`` (the group's models in the QP), or None, its local droop share, without
        one; each refusal is counted."""
        now = previous if previous is not None and len(previous) == len(models) else [None] * len(models)
        for i, why in enumerate(whys):
            if why:
                self.reject_model(gid, f"unit {i} {why}; {'previous model kept' if now[i] else 'droop share'}")
        return [now[i] if why else m for i, (m, why) in enumerate(zip(models, whys))]

    def _take_due(self, gid: int) -> bool:
        """Move the newest of the group's pending models that is due (all of them before the
        first step) to self.models; True if one was."""
        queue = self.pending.get(gid, [])
        ready = [self.last_k is None or e[0] <= self.last_k for e in queue]
        if not any(ready):
            return False
        # the latest step among the due ones; of equal steps, the last to arrive
        i = max((j for j, r in enumerate(ready) if r), key=lambda j: (queue[j][0], j))
        _, self.model_stamp_s[gid], self.models[gid] = queue[i]
        rest = [e for e, r in zip(queue, ready) if not r]
        if rest:
            self.pending[gid] = rest
        else:
            del self.pending[gid]
        return True

    def _unfit(self, gid: int, models) -> str:
        """models.unfit_for_control of each model, with the group's inertia and omega_min when a
        state has given them (the bound on what the inertia allows)."""
        st = self.states[gid][max(self.states[gid])] if self.states.get(gid) else None
        h, wmin = (st.inertia_s, st.omega_min_pu) if st is not None else (0.0, 0.0)
        for m in models:
            if m is None:   # a unit of a per-unit list without a model
                continue
            why = model_kinds.unfit_for_control(m, h, wmin, rho_max=math.inf)   # stability: model_problem
            if why:
                return f"unfit for control: {why}"
        return ""

    def apply_models(self) -> None:
        """Hand the models due (add_model) to the QP (refactorises OSQP)."""
        due = [g for g in list(self.pending) if self._take_due(g)]
        if self.mpc is None or not due:   # without a QP yet, _ensure_mpc sets them when it builds one
            return
        for g in due:
            self._set_group_model(g)
        self.mpc.refresh()
        if not self.warmed and all(self.states[g] for g in self.gids):
            self._warm_up(self._latest_states())

    def add_state(self, gid: int, k: int, state: GroupState) -> str:
        """A group's state of step k; returns why it was refused ('' = taken; counted)."""
        why = state_problem(state)
        if why:
            self.rejected_states[gid].add(1, why)
            return why
        self.states[gid][k] = state
        if self.mpc is None and all(self.states[g] for g in self.gids):
            latest = self._latest_states()
            self._ensure_mpc(latest)
            self._warm_up(latest)
        for old in [j for j in self.states[gid] if j < k - KEEP_STEPS]:
            del self.states[gid][old]
        return ""

    def reject_model(self, gid: int, reason: str) -> None:
        """A model refused: unreadable, or unfit for control (counted for diagnostics and
        /mpc/status)."""
        self.rejected_models[gid].add(1, reason)
        self.models_rejected += 1
        self.last_model_rejection = f"group {gid}: {reason}"

    def check_tick(self, k: int, frequency_hz: float, f_ref_hz: float, delta_f_hz: float) -> str:
        """Why a frequency sample for step k must not be used ('' = usable); refusals are counted."""
        newest = max((max(st) for st in self.states.values() if st), default=None)
        why = check_tick(frequency_hz, f_ref_hz, delta_f_hz, k, self.last_k, self.ticks,
                         self.v["max_abs_delta_f_hz"], newest)
        if why:
            self.rejected_ticks.add(1, why)
        return why

    def add_tick(self, k: int, delta_f_hz: float, stamp=None) -> None:
        """A frequency sample that passed check_tick; ``stamp`` is handed back with its step."""
        self.ticks[k] = (float(delta_f_hz), stamp)
        for old in [j for j in self.ticks if j < k - KEEP_STEPS]:
            del self.ticks[old]

    # -- steps ---------------------------------------------------------------------------
    def take_steps(self) -> Iterator[Step]:
        """Every step whose tick and states are in, or whose missing states are stale, one at
        a time: models that arrived meanwhile reach the QP after the caller has sent a step's
        P_ref, before the next step is solved."""
        dt = self.v["dt_s"]
        # a controller that was held up (a stalled process) commands the newest step: a group
        # that sent its state of step k has taken every step before k, so their P_ref is late
        complete = [k for k in self.ticks if all(k in self.states[g] for g in self.gids)]
        for k in [j for j in self.ticks if complete and j < max(complete)]:
            del self.ticks[k]
            self.skipped_steps.add(1, f"step {k}: the plant had moved on")
        for k in sorted(self.ticks):
            complete = all(k in self.states[g] for g in self.gids)
            if not complete:
                latest = {g: max(self.states[g]) if self.states[g] else None for g in self.gids}
                if not (all(latest[g] is not None for g in self.gids) and all(
                        latest[g] >= k or (k - latest[g]) * dt > self.v["stale_after_s"] for g in self.gids)):
                    continue
            if not self._models_known(k):
                if self.held_k != k:   # the caller tries again on the identifier's next message
                    self.held = (k, time.monotonic())
                return
            self.held = None
            self.apply_models()     # a model due at the last step that came after it
            tick = self.ticks.pop(k)
            self.stale_groups = [] if complete else [g for g in self.gids if k not in self.states[g]]
            states = {g: self.states[g][k if complete else latest[g]] for g in self.gids}
            yield self._step(k, tick, states, f"stale measurement from groups {self.stale_groups}"
                             if self.stale_groups else "")
            self.apply_models()
        self.held = None

    def _step(self, k: int, tick: tuple, states: dict, stale: str) -> Step:
        t0 = time.perf_counter()
        df, stamp = tick
        self._ensure_mpc(states)
        v = self.v
        omega, wind, pm, pref, bounds = self._inputs(states)
        kdf, policy, mpc = v["kdf_pu_per_hz"], v["policy"], self.mpc
        if policy == "mppt":
            mpc.observe(omega, wind, pref)     # a model whose state is its delays keeps consecutive ones
            res = mpc.allocate_baseline("mppt", pm, df, kdf, p_max_pu=bounds.p_hi_pu)
        elif policy == "droop" or stale:   # local droop's rule: beyond the reserve, kinetic energy
            mpc.observe(omega, wind, pref)
            res = mpc.allocate_baseline("droop", pm, df, kdf, stale, p_max_pu=bounds.p_short_pu)
        elif policy == "available_power_order":
            mpc.observe(omega, wind, pref)
            res = mpc.allocate_baseline(policy, pm, df, kdf, p_max_pu=bounds.p_short_pu,
                                        p_avail_pu=self._reserve(states)[0])
        else:
            res = mpc.step(omega, wind, pm, pref, df, kdf, bounds)
        res = mpc.make_safe(res, pm)  # never command a non-finite or out-of-bounds value
        p = {g: res.p_ref_pu[self.unit_index[g]] for g in self.gids}
        self.last_k = k
        self.first_k = k if self.first_k is None else self.first_k
        share = sorted({g for g in self.gids for i in self.unit_index[g] if i in set(res.unmodelled)})
        return Step(k, policy, kdf, df, res, p, t0, list(self.stale_groups), stamp, share,
                    self.models_accepted, self.models_rejected, self.last_model_rejection)

    def record(self, step: Step, step_time_s: float) -> None:
        """A step as it went out (its whole time, publication included), for diagnostics."""
        self.period.add(step.result, step_time_s)

    def statuses(self, active: bool, state_label: str, frequency_age_s: float | None,
                 frequency_timeout_s: float, model_max_age_s: float, **values) -> list:
        """/diagnostics of one period: the controller, the frequency input, each group's model
        and state (level rules of wfc_ros.core.diagnostics); starts the next period."""
        v = self.v
        waited = (self.last_k - self.first_k) * v["dt_s"] if self.last_k is not None and self.first_k is not None else None
        warming = not self.has_all_models() and (waited is None or waited <= v["model_warmup_s"])
        first = self.period.steps > 0 and not self.period_reported
        self.period_reported = self.period_reported or self.period.steps > 0
        out = [("controller", self.period.status(active, state_label, warming, first, policy=v["policy"],
                                                 kdf_pu_per_hz=v["kdf_pu_per_hz"], last_step=self.last_k,
                                                 models_accepted=self.models_accepted,
                                                 models_rejected=self.models_rejected, models_late=self.models_late,
                                                 **({"identification_waits_timed_out": self.ident_waits_timed_out}
                                                    if v["wait_for_identification"] else {}), **values))]
        self.period = dg.StepPeriod()
        rt = self.rejected_ticks
        freq = dg.input_status("frequency", frequency_age_s, frequency_timeout_s, rt.take(), rt.last_reason,
                               rejected_total=rt.total)
        if state_label == "unconfigured":
            freq = dg.Status(dg.OK, "not subscribed (unconfigured)", freq.values)
        out.append(("frequency input", freq))
        for g in self.gids:
            ms, rm = self.models.get(g), self.rejected_models[g]
            age_s = None
            if ms and self.last_k is not None:
                age_s = self.last_k * v["dt_s"] - self.model_stamp_s.get(g, 0.0)
            st = dg.model_status(bool(ms), age_s, model_max_age_s, rm.take(), rm.last_reason, waited,
                                 v["model_warmup_s"], alpha=_alpha_of(ms))
            rs = self.rejected_states[g]
            n_bad = rs.take()
            if n_bad and st.level < dg.WARN:
                st = dg.Status(dg.WARN, f"{n_bad} state(s) rejected in the last period: {rs.last_reason}",
                               {**st.values, "states_rejected": rs.total})
            if g in self.stale_groups and st.level < dg.ERROR:
                st = dg.Status(dg.STALE, f"state stale (older than stale_after_s {v['stale_after_s']:g} s): "
                                         "droop allocation", st.values)
            out.append((f"group_{g}", st))
        return out

    # -- layout and warm-up ----------------------------------------------------------------
    def _ensure_mpc(self, states: dict) -> None:
        layout = [(g, states[g].n_units) for g in self.gids]
        if self.layout == layout:
            return
        w, pmin, pmax, omin, omax = [], [], [], [], []
        self.unit_index, i = {}, 0
        for g, n in layout:
            s = states[g]
            self.unit_index[g] = list(range(i, i + n))
            i += n
            w += [s.rated_power_mw] * n
            pmin += [s.p_min_pu] * n
            pmax += [s.p_max_pu] * n
            omin += [s.omega_min_pu] * n
            omax += [s.omega_max_pu] * n
        v = self.v
        held = self._reserve(states)[2]   # a unit that holds a reserve has its own rho_dev
        self.mpc = FarmMpc(w, pmin, pmax, omin, omax, v["p_rate_pu_per_s"] * v["dt_s"], v, v["dt_s"],
                           rho_dev_pu=np.where(held, v["rho_dev_reserve"], v["rho_dev"]))
        self.layout = layout
        for g in list(self.models):   # models taken before the group's inertia was known: checked now
            whys = [self._unfit(g, [m]) for m in self.models[g]]
            why = _group_refusal(whys)
            if why:
                del self.models[g]
                self.reject_model(g, why)
            elif any(whys):
                self.models[g] = self._keep_unit_models(g, self.models[g], whys, None)
        for g in self.models:
            self._set_group_model(g)
        self.mpc.prepare()  # factorise now, outside the control loop, once a model is in

    def _set_group_model(self, g: int) -> None:
        ms, units = self.models[g], self.unit_index[g]
        if len(ms) == len(units):
            for i, m in zip(units, ms):
                if m is None:
                    self.mpc.clear_model(i)
                else:
                    self.mpc.set_model(i, m)
        else:  # the group's units share one model
            self.mpc.set_model(units, ms[0])

    def _latest_states(self) -> dict:
        return {g: self.states[g][max(self.states[g])] for g in self.gids}

    def _stacked(self, states: dict):
        """omega, wind, P_MPPT and applied P_ref of every unit, groups in group_ids order."""
        return tuple(np.concatenate([np.asarray(getattr(states[g], f), float) for g in self.gids])
                     for f in ("omega_r_pu", "wind_speed_mps", "p_mppt_pu", "p_ref_pu"))

    def _inputs(self, states: dict):
        """omega, wind, baseline and applied P_ref of every unit, and the step's bounds (the
        modes p_ref_upper_bound and omega_upper_bound resolved for FarmMpc.step)."""
        omega, wind, pm, pref = self._stacked(states)
        base, p_hi = self._headroom(states, pm)
        v = self.v
        return omega, wind, base, pref, self.mpc.bounds(p_hi, v["p_ref_upper_bound"] == "p_avail_then_p_max",
                                                        v["omega_upper_bound"], self._underspeed_cap(omega, base))

    def _underspeed_cap(self, omega, base):
        """Per unit, the P_ref cap of underspeed_band_pu: the baseline plus the headroom to
        p_max scaled by (omega - omega_min) / band within the band; None when no unit is in it."""
        band = self.v["underspeed_band_pu"]
        if band <= 0.0:
            return None
        frac = np.clip((omega - self.mpc.om_min) / band, 0.0, 1.0)
        if np.all(frac >= 1.0):
            return None
        return np.where(frac < 1.0, base + (self.mpc.p_max - base) * frac, np.inf)

    def _reserve(self, states: dict):
        """Per unit: the available power and the deloaded order (NaN where not published), and
        whether it holds a reserve (its deloaded order below its available power)."""
        pa, pd = ([np.asarray(getattr(states[g], f), float) if getattr(states[g], f) is not None
                   else np.full(states[g].n_units, np.nan) for g in self.gids] for f in ("p_avail_pu", "p_deload_pu"))
        pa, pd = np.concatenate(pa), np.concatenate(pd)
        return pa, pd, np.isfinite(pa) & np.isfinite(pd) & (pd < pa - 1e-9)

    def _headroom(self, states: dict, pm: np.ndarray):
        """(baseline, upper bound) per unit. A unit that holds a reserve (p_deload < p_avail)
        has the droop requirement taken on its deloaded order, and P_ref at most its available
        power; any other unit keeps P_MPPT and no bound beyond p_max (None if no unit holds one)."""
        pa, pd, held = self._reserve(states)
        if not held.any():
            return pm, None
        if self.v["p_ref_upper_bound"] == "p_max":
            pa = np.concatenate([np.full(states[g].n_units, states[g].p_max_pu) for g in self.gids])
        return np.where(held, pd, pm), np.where(held, pa, np.inf)

    def _warm_up(self, states: dict) -> None:
        """One solve on the first measurements (delta_f = 0, not commanded): the first real
        step then starts warm instead of from zero (a cold start of 150 units took > 50 ms)."""
        if self.mpc is None or not self.mpc.any_model or self.v["policy"] != "mpc":
            return
        self.warmed = True
        omega, wind, pm, pref, bounds = self._inputs(states)
        r = self.mpc.step(omega, wind, pm, pref, 0.0, self.v["kdf_pu_per_hz"], bounds)
        self.log(f"warm-up solve: {r.status}, {r.iterations} iterations, {r.solve_s * 1e3:.1f} ms")
