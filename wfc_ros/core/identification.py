"""Online SDMD identification of one turbine group (the core of the identification node).

Samples arrive one per control step. Each is validated (wfc_ros.core.samples, the rules
clean_samples applies too); good ones enter a sliding-window RecursiveSdmd and a buffer of the same window.
Every ``update_period_s`` a candidate model is solved from the window and published only if

  1. the window holds at least ``min_samples`` good samples,
  2. the regressors are not ill-conditioned (condition <= ``max_condition``),
  3. it is fit for control (wfc_ros.core.models.unfit_for_control: stable, more P_ref slows the
     rotor at once and over 10 s, within what the unit's inertia allows once a state gives it),
  4. residual test: its mean eq.-(30) error of 100-step predictions over the most recent
     ``test_samples`` samples (holdout_score; a divergent prediction scores inf) is no
     larger than the current model's on the same samples.

A spectral radius of A above RHO_MAX does not block a model that passes the residual test
(low-excitation windows often give 1.005-1.02); it is published in the message and noted.

Otherwise the current model is kept and the reason is returned. alpha is selected once, by
holdout on the first full window (select_alpha), unless given. With ``method`` arx the
candidate is instead the ARX on delays (wfc_ros.core.arx), under the same residual test, and
every ``arx_reselect_s`` its window and delays are chosen again on the
window's latest contiguous samples (select_arx), and between, it is solved from the recursive
sums of that window (RecursiveArx). Given the blade pitch, it is fitted on the rows of the
latest sample's pitch regime, and chosen again as soon as the latest sample is in the other
regime. numpy only; no rclpy.
"""
from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from wfc_ros.core.arx import RecursiveArx, pitch_regime, regime_name, select_arx
from wfc_ros.core.models import RHO_MAX, holdout_score, persistence_score, spectral_radius, unfit_for_control
from wfc_ros.core.params import DT_S, Param, group_ids_param, spec
from wfc_ros.core.samples import OMEGA_RANGE_PU, P_RANGE_PU, sample_problem
from wfc_ros.core.sdmd import RecursiveSdmd, SdmdModel, choose_alpha, lift

IDENT_PARAMS = (
    Param("observables", "paper", "", "observable set: 'paper' (eq. 16 as printed) or 'inverse' (exp(-alpha v/omega))", "paper eq. 16; model-data.md", choices=("paper", "inverse")),
    Param("alpha", 0.0, "", "exponent of the exp observable; 0 = select by holdout on the first window", "issue 3", lo=0.0),
    Param("window_samples", 6000, "samples", "sliding window of the recursive fit (10 min at 0.1 s)", "paper section IV.A", lo=200),
    Param("forgetting", 1.0, "", "exponential forgetting factor; 1 = plain sliding window", "issue 3", lo=0.5, hi=1.0, research="experiments/README.md"),
    Param("min_samples", 450, "samples", "good samples needed before a first model is published (45 s at 0.1 s; method arx needs 120 more than its 300-sample holdout)", "issue 32: the first QP step within 60 s of simulated time", lo=150),
    Param("model_warmup_s", 60.0, "s", "sim time of good samples during which no model yet is the designed warm-up (OK); after it, ERROR", "issue 32 (the first QP step within 60 s)", lo=0.0),
    Param("update_period_s", 1.0, "s", "how often a new model is solved and tested", "our choice", lo=0.1),
    Param("test_samples", 600, "samples", "recent samples of the residual test (1 min)", "our choice", lo=150),
    Param("max_condition", 1e14, "", "ill-conditioned window above this Gram condition number: keep the old model", "our choice", lo=1.0),
    Param("candidate_tolerance", 0.05, "", "every candidate no better than the current model is kept quietly (counted, no WARN, no log line); those worse by at most this share of its recent score are counted apart (models_kept_within_tolerance in /diagnostics)", "issues 16 and 32 (keeping a good model is normal operation)", lo=0.0, hi=1.0),
    Param("max_gap_s", 0.15, "s", "a larger gap between stamps splits the window", "1.5 control steps", lo=0.0, lo_open=True),
    Param("method", "arx", "", "the group model: paper (eq. 20 by the recursive least squares) or arx (the ARX on delays of omega, v and P_ref, its window and delays chosen by holdout on the window's latest contiguous samples every arx_reselect_s, and between, solved from its recursive sums each update; given the blade pitch, on the rows of the latest sample's pitch regime, chosen again when it changes)", "issue 32: the strongest online on development seeds 2-6 (experiments/online_method); the paper's case (config/paper_case.yaml) sets paper", choices=("paper", "arx")),
    Param("arx_reselect_s", 60.0, "s", "method arx: how often the ARX's fitting window and delays are chosen again (select_arx, about 18 ms); between, each update solves the chosen ARX from its recursive sums (about 0.1 ms)", "our choice", lo=0.0),
)


# The identification node's parameters: the identifier's and its ROS side's.
IDENT_NODE_PARAMS = spec((
    DT_S,
    group_ids_param("turbine groups to identify"),
    Param("initial_model_files", [""], "", "model JSON per group (group_ids order), published at start; [''] = none", "e.g. fitted on recorded history by `wfc identify`"),
), IDENT_PARAMS)


@dataclass
class Counts:
    accepted: int = 0
    rejected_nonfinite: int = 0
    rejected_range: int = 0
    rejected_wind: int = 0
    rejected_stamp: int = 0
    gaps: int = 0
    models_published: int = 0
    models_kept: int = 0
    models_kept_close: int = 0   # of those, within candidate_tolerance of the current model
    models_unfit: int = 0        # candidates refused as unfit for control (models.unfit_for_control)

    @property
    def rejected(self) -> int:
        return self.rejected_nonfinite + self.rejected_range + self.rejected_wind + self.rejected_stamp


@dataclass
class GroupIdentifier:
    values: dict
    dt_s: float = 0.1
    omega_range: tuple = OMEGA_RANGE_PU
    p_range: tuple = P_RANGE_PU
    counts: Counts = field(default_factory=Counts)

    def __post_init__(self):
        v = self.values
        self.alpha = v["alpha"] if v["alpha"] > 0 else None
        self.rec: RecursiveSdmd | None = None
        n = int(v["window_samples"])
        self.buf = deque(maxlen=n)        # rows (t_k, omega_k, P_ref over [t_k, t_k+1], v_k, pitch_k) of the window
        self.pending = None               # the latest sample (t, omega, v, pitch), waiting for its P_ref
        self.last_t = None
        self.model = None            # the model in use (a kind of wfc_ros.core.models)
        self.model_score = math.inf
        self.model_skill = None      # 1 - model_score / holding omega's, on the same recent samples
        self.next_update_t = -math.inf
        self.last_reason = "waiting for data"
        self.last_quiet = False
        self.arx_rec: RecursiveArx | None = None    # method arx: the chosen ARX's recursive sums
        self.next_select_t = -math.inf
        self.inertia_s, self.omega_min_pu = 0.0, 0.0   # the unit's, once a state gives them (the gain bound)

    def start_from(self, model) -> None:
        """Use ``model`` until a candidate beats it (an initial model file). A model on this
        identifier's lift gives the recursive fit its alpha."""
        self.model = model
        if model.state_key == ("lift", self.values["observables"]):
            self.alpha = model.alpha

    def _new_recursive(self):
        v = self.values
        self.rec = RecursiveSdmd(v["observables"], self.alpha, v["window_samples"], v["forgetting"], self.dt_s)
        for i, (_, w, p, vv, _) in enumerate(self.buf):  # rebuild from the buffer (once, at alpha selection)
            if i and self.buf[i][0] - self.buf[i - 1][0] > self.values["max_gap_s"]:
                self.rec.reset_segment()
            self.rec.add(w, p, vv)

    def add(self, t_s: float, omega: float, p_ref: float, v: float, pitch_deg: float = math.nan) -> str | None:
        """One sample as a turbine group reports it at t_k: omega_k, v_k, the blade pitch, and
        ``p_ref`` the order applied over [t_k-1, t_k]. That order is the input of the previous
        sample's step (it moved omega_k-1 to omega_k), so it completes the previous sample's row
        (t_k-1, omega_k-1, P_ref,k-1, v_k-1): the rows pair omega_k+1 with the P_ref applied over
        [t_k, t_k+1], as the MPC's models use it (eq. 26) and as the pre-run history records it.
        Returns a rejection reason or None; rejected samples never enter. The pitch only sets the
        ARX's regime; a non-finite one (not measured) leaves a window that holds it without one."""
        c = self.counts
        bad = sample_problem(t_s, omega, p_ref, v, self.last_t, self.omega_range, self.p_range)
        if bad:
            setattr(c, bad[0], getattr(c, bad[0]) + 1)
            return bad[1]
        gap = self.last_t is not None and t_s - self.last_t > self.values["max_gap_s"]
        if gap:
            c.gaps += 1
            for r in (self.rec, self.arx_rec):
                if r is not None:
                    r.reset_segment()
        elif self.pending is not None:   # the previous sample's row, with the order applied after it
            t0, w0, v0, th0 = self.pending
            self.buf.append((t0, w0, float(p_ref), v0, th0))
            if self.rec is not None:
                self.rec.add(w0, p_ref, v0)
            if self.arx_rec is not None:
                self.arx_rec.add(w0, p_ref, v0, th0)
        self.last_t = t_s
        self.pending = (t_s, omega, v, float(pitch_deg) if math.isfinite(pitch_deg) else math.nan)
        c.accepted += 1
        return None

    def _recent(self, n):
        a = np.array(list(self.buf)[-n:])
        return a[:, 1], a[:, 2], a[:, 3]

    def update(self, t_s: float) -> tuple:
        """Solve and test a candidate if due; (model to publish or None, reason)."""
        v = self.values
        if t_s < self.next_update_t:
            return None, "not due"
        self.next_update_t = t_s + v["update_period_s"]
        if len(self.buf) < v["min_samples"]:
            self.last_reason = f"waiting for data ({len(self.buf)}/{v['min_samples']} good samples)"
            return None, self.last_reason
        if v["method"] == "arx":
            return self._update_arx(t_s)
        if self.rec is None:
            if self.alpha is None:
                w, p, vv = self._recent(len(self.buf))
                try:
                    self.alpha, _ = choose_alpha(w, p, vv, v["observables"])
                except ValueError as exc:
                    self.last_reason = f"no usable alpha yet: {exc}"
                    return None, self.last_reason
            self._new_recursive()
        cand = self.rec.model()
        if not (cand.condition <= v["max_condition"]) or not np.isfinite(cand.A).all():
            return self._keep(f"ill-conditioned window (condition {cand.condition:.2e} > {v['max_condition']:.0e}): "
                              "too little excitation, previous model kept")
        return self._test(cand, one_step_rms)

    def _update_arx(self, t_s: float):
        """A candidate ARX: every arx_reselect_s its window and delays are chosen again on the
        window's latest contiguous samples (a gap splits it) and it is fitted there; between,
        it is solved from the recursive sums of that window, which slide with the samples. A
        model of one pitch regime is chosen again once the latest sample is in the other."""
        v = self.values
        rec = self.arx_rec
        switched = (rec is not None and rec.regime != ""
                    and regime_name(bool(pitch_regime(self.buf[-1][4]))) != rec.regime)
        if rec is None or t_s >= self.next_select_t or switched:
            a = np.array(self.buf)
            gaps = np.flatnonzero(np.diff(a[:, 0]) > v["max_gap_s"])
            a = a[gaps[-1] + 1:] if gaps.size else a
            if len(a) < v["min_samples"]:
                return self._keep(f"waiting for contiguous data ({len(a)}/{v['min_samples']} samples "
                                  "since the last gap), previous model kept")
            pitch = a[:, 4] if np.isfinite(a[:, 4]).all() else None
            try:
                fitted, _ = select_arx(a[:, 1], a[:, 2], a[:, 3], dt_s=self.dt_s, pitch_deg=pitch, for_control=True,
                                       inertia_s=self.inertia_s, omega_min_pu=self.omega_min_pu)
            except ValueError as exc:
                return self._keep(f"no ARX candidate: {exc}; previous model kept")
            self.arx_rec = RecursiveArx(fitted.lags, fitted.window - fitted.lags, self.dt_s, fitted.regime)
            for _, w, p, vv, th in a[-fitted.window:]:
                self.arx_rec.add(w, p, vv, th)
            self.next_select_t = t_s + v["arx_reselect_s"]
        else:
            try:
                fitted = self.arx_rec.model()
            except (ValueError, np.linalg.LinAlgError) as exc:
                return self._keep(f"no ARX candidate from the recursive sums: {exc}; previous model kept")
        return self._test(fitted, lambda m, w, p, vv: m.residual_rms)

    def _test(self, cand, residual):
        """Fit for control (models.unfit_for_control, with the unit's inertia once known), then
        the residual test (3.) against the current model on the recent samples; publish or keep.
        An unfit candidate is counted and its reason logged (a WARN in /diagnostics); one that
        scores no better than the model in use is counted quietly."""
        v = self.values
        why = unfit_for_control(cand, self.inertia_s, self.omega_min_pu)
        if why:
            self.counts.models_unfit += 1
            return self._keep(f"candidate unfit for control: {why}; previous model kept")
        w, p, vv = self._recent(min(v["test_samples"], len(self.buf)))
        score = holdout_score(cand, w, p, vv)
        old = holdout_score(self.model, w, p, vv) if self.model is not None else math.inf
        if not score <= old:
            self.counts.models_kept_close += score <= old * (1.0 + v["candidate_tolerance"])
            return self._keep(f"candidate no better on the last {len(w)} samples ({score:.4f} > {old:.4f} p.u.), "
                              "previous model kept", quiet=True)
        cand.residual_rms = residual(cand, w, p, vv)
        self.model, self.model_score = cand, score
        hold = persistence_score(w)
        self.model_skill = 1.0 - score / hold if hold > 0 else -math.inf   # against holding omega
        self.counts.models_published += 1
        rho = spectral_radius(cand)
        note = f"; A not strictly stable (spectral radius {rho:.4f})" if rho > RHO_MAX else ""
        self.last_reason = f"updated (recent 100-step RMSE {score:.4f} p.u.{note})"
        self.last_quiet = False
        return cand, self.last_reason

    def _keep(self, reason, quiet: bool = False):
        """Keep the current model; ``quiet``: a candidate no better than it (no news)."""
        self.counts.models_kept += 1
        self.last_quiet = quiet
        self.last_reason = reason
        return None, reason


def one_step_rms(model: SdmdModel, omega, p_ref, v) -> float:
    """RMS of one-step rotor-speed residuals omega_k+1 - (A z_k + B u_k)[0] [pu]."""
    z = lift(omega[:-1], v[:-1], model.observables, model.alpha)
    u = np.column_stack([p_ref[:-1], v[:-1]])
    pred = z @ model.A[0] + u @ model.B[0]
    return float(np.sqrt(np.mean((omega[1:] - pred) ** 2)))


@dataclass
class IdentUpdate:
    """What one group state did: the model to publish (or None), the identifier's reason, and
    whether to log it ("info", "warning" or "": no news)."""
    model: object
    reason: str
    log: str = ""


class FarmIdentifier:
    """Every group's GroupIdentifier, fed with the groups' states as the identification node
    and the in-process closed loop both receive them: the unit means of a state, an exact
    re-send ignored (a group re-announces its initial state), each reason logged once."""

    def __init__(self, values: dict):
        self.values = values
        self.idents = {g: GroupIdentifier(values, values["dt_s"]) for g in values["group_ids"]}
        self.last_sample: dict = {}
        self.repeats = {g: 0 for g in values["group_ids"]}
        self.reasons: dict = {}
        self.newest_stamp_ns: dict = {}                          # group -> its newest state processed
        self.newest_model_ns = {g: -1 for g in values["group_ids"]}   # group -> its newest model's stamp

    def start_from(self, gid: int, model) -> None:
        """The group's initial model (published with stamp 0)."""
        self.idents[gid].start_from(model)
        self.newest_model_ns[gid] = max(self.newest_model_ns[gid], 0)

    def progress(self) -> tuple:
        """(the newest stamp every group's states are processed up to, or None before each has
        sent one; {group: its newest model's stamp, -1 none}) [ns]: what the MPC waits for in
        lock-step (its wait_for_identification)."""
        done = [self.newest_stamp_ns.get(g) for g in self.idents]
        return (None if None in done else min(done)), dict(self.newest_model_ns)

    def add_state(self, gid: int, stamp_ns: int, omega, p_ref, v, pitch=None, inertia_s: float = 0.0,
                  omega_min_pu: float = 0.0) -> IdentUpdate:
        """One group state (per-unit arrays; pitch None or of another length: not measured;
        inertia_s and omega_min_pu of one unit, 0: not known). A reason is logged when it is
        news: the first of its kind (numbers aside) since the last different one; a candidate
        no better than the model in use is never news."""
        ident = self.idents[gid]
        self.newest_stamp_ns[gid] = max(int(stamp_ns), self.newest_stamp_ns.get(gid, int(stamp_ns)))
        omega = np.asarray(omega, float)
        sample = (int(stamp_ns), float(np.mean(omega)), float(np.mean(p_ref)), float(np.mean(v)))
        if sample == self.last_sample.get(gid):
            self.repeats[gid] += 1
            return IdentUpdate(None, "exact repeat")
        self.last_sample[gid] = sample
        if inertia_s > 0.0 and omega_min_pu > 0.0:
            ident.inertia_s, ident.omega_min_pu = float(inertia_s), float(omega_min_pu)
        pitch = np.asarray(pitch if pitch is not None else [], float)
        t = stamp_ns * 1e-9
        ident.add(t, *sample[1:], float(np.mean(pitch)) if pitch.size == omega.size else math.nan)
        model, reason = ident.update(t)
        if model is not None:
            self.newest_model_ns[gid] = int(stamp_ns)
        log = ""
        if reason != "not due" and not (model is None and ident.last_quiet):
            kind = _NUMBER.sub("#", reason)
            if model is not None or kind != self.reasons.get(gid, ("", ""))[0]:
                log = "info" if model is not None or "waiting" in reason else "warning"
            self.reasons[gid] = (kind, reason)
        return IdentUpdate(model, reason, log)

    def last_reason(self, gid: int) -> str:
        return self.reasons.get(gid, ("", ""))[1]


_NUMBER = re.compile(r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?")
