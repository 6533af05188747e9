"""The peer a user would otherwise pick: nonlinear MPC of the plant model with CasADi + IPOPT.

Benchmark-only (requirements-bench.txt). Same objective (22) and regularisation, same hard
droop equality, P bounds, rate limits and soft rotor-speed bounds, same horizon and the same
held delta_f, wind and P_MPPT as wfc_ros.core.mpc, but on the physical model, not SDMD:

    omega_t+1 = omega_t + dt (P_m(omega_t, v) - P_t) / (2 H omega_t),   H = H_R + H_G
    P_m = c_aero cp_GE(lambda, 0) v^3,  lambda = 56.6 omega / v       (single-mass, no pitch)

Full horizon resolution (no move blocking), multiple shooting, IPOPT warm-started from the
previous solution.

``pitch_limited=True`` (for deloaded units): the pitch is an ideal speed limiter at omega_max,
omega_t+1 = min(omega_max, omega_t + ...) (a smooth minimum), and step() takes per-unit upper
bounds on P (the available power) and the deloaded baseline in place of P_MPPT.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np

from sim_nodes.dfig import CP_ALPHA, DfigParams


class CasadiNmpc:
    def __init__(self, weights_mw, p: DfigParams, horizon: int = 100, dt_s: float = 0.1,
                 weight_omega: float = 1e4, rho_move: float = 1e-2, slack_q: float = 1e4, slack_l: float = 1e2,
                 pitch_limited: bool = False):
        n = len(weights_mw)
        wn = np.asarray(weights_mw, float) / np.sum(weights_mw)
        T = horizon
        self.n, self.T = n, T
        P = ca.SX.sym("P", n, T)
        W = ca.SX.sym("W", n, T)           # omega_1..T
        S = ca.SX.sym("S", n)
        par = ca.SX.sym("par", 4 * n + 1)  # omega0, v, p_mppt (unused but kept), p_prev, req
        w0, v, pprev, req = par[:n], par[n:2 * n], par[3 * n:4 * n], par[4 * n]
        H = p.h_turbine_s + p.h_generator_s
        a = CP_ALPHA[0]
        obj, g, lbg, ubg = 0, [], [], []
        for i in range(n):
            prev_w = w0[i]
            prev_p = pprev[i]
            for t in range(T):
                lam = p.tip_speed_coeff * prev_w / v[i]
                cp = (((a[4] * lam + a[3]) * lam + a[2]) * lam + a[1]) * lam + a[0]
                pm = p.aero_power_coeff * cp * v[i] ** 3
                nxt = prev_w + dt_s * (pm - P[i, t]) / (2 * H * prev_w)
                if pitch_limited:   # smooth min(nxt, omega_max), width 1e-4 pu
                    d = nxt - p.omega_max_pu
                    nxt = 0.5 * (nxt + p.omega_max_pu - ca.sqrt(d * d + 1e-8))
                g.append(W[i, t] - nxt)
                lbg.append(0.0)
                ubg.append(0.0)
                g.append(P[i, t] - prev_p)                       # rate limit
                lbg.append(-p.p_rate_pu_per_s * dt_s)
                ubg.append(p.p_rate_pu_per_s * dt_s)
                g.append(W[i, t] + S[i])                          # soft rotor-speed bounds
                lbg.append(p.omega_min_pu)
                ubg.append(ca.inf)
                g.append(W[i, t] - S[i])
                lbg.append(-ca.inf)
                ubg.append(p.omega_max_pu)
                obj += weight_omega * (W[i, t] - prev_w) ** 2 + rho_move * (P[i, t] - prev_p) ** 2
                prev_w, prev_p = W[i, t], P[i, t]
            obj += slack_q * S[i] ** 2 + slack_l * S[i]
        for t in range(T):                                        # droop equality, every step
            g.append(ca.dot(ca.DM(wn), P[:, t]) - req)
            lbg.append(0.0)
            ubg.append(0.0)
        x = ca.vertcat(ca.reshape(P, -1, 1), ca.reshape(W, -1, 1), S)
        self.nx = x.shape[0]
        self.lbx = np.concatenate([np.full(n * T, p.p_min_pu), np.full(n * T, 0.3), np.zeros(n)])
        self.ubx = np.concatenate([np.full(n * T, p.p_max_pu), np.full(n * T, 2.0), np.full(n, np.inf)])
        self.lbg, self.ubg = np.array(lbg), np.array(ubg)
        self.solver = ca.nlpsol("nmpc", "ipopt", {"x": x, "f": obj, "g": ca.vertcat(*g), "p": par},
                                {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                                 "ipopt.tol": 1e-8, "ipopt.max_iter": 200,
                                 "ipopt.warm_start_init_point": "yes"})
        self.wn = wn
        self.p = p
        self.x0 = None
        self.lam_g = None
        self.lam_x = None

    def step(self, omega, v, p_mppt, p_prev, delta_f_hz, kdf, p_hi=None):
        n, T = self.n, self.T
        req = float(self.wn @ p_mppt) - kdf * delta_f_hz
        par = np.concatenate([omega, v, p_mppt, p_prev, [req]])
        if self.x0 is None:
            self.x0 = np.concatenate([np.tile(p_prev, T), np.tile(omega, T), np.zeros(n)])  # column-major
        t0 = time.perf_counter()
        ubx = self.ubx
        if p_hi is not None:   # per-unit P bounds this step (column-major: P[i, t] at t * n + i)
            ubx = ubx.copy()
            ubx[:n * T] = np.tile(np.clip(p_hi, self.p.p_min_pu, self.p.p_max_pu), T)
            req = min(req, float(self.wn @ ubx[:n]))
            par[-1] = req
            self.x0[:n * T] = np.minimum(self.x0[:n * T], ubx[:n * T])
        kw = {"x0": self.x0, "p": par, "lbx": self.lbx, "ubx": ubx, "lbg": self.lbg, "ubg": self.ubg}
        if self.lam_g is not None:
            kw.update(lam_g0=self.lam_g, lam_x0=self.lam_x)
        sol = self.solver(**kw)
        dt = time.perf_counter() - t0
        ok = self.solver.stats()["success"]
        x = np.array(sol["x"]).ravel()
        self.x0, self.lam_g, self.lam_x = x, np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel()
        Pm = x[:n * T].reshape(T, n).T  # casadi reshape is column-major: P[i, t] at t * n + i
        p0 = Pm[:, 0]
        if not ok or not np.all(np.isfinite(p0)):
            p0 = np.clip(p_mppt - kdf * delta_f_hz, self.p.p_min_pu, self.p.p_max_pu)
        return p0, dt, ok, float(self.wn @ (p0 - p_mppt) + kdf * delta_f_hz)


def farm_controller(nm: CasadiNmpc, kdf: float, baseline: str = "p_mppt_pu", bound: str | None = None):
    """A FarmSim controller around the peer: each step it reads every group's last sample
    (omega, wind, the baseline field, P_ref and, with ``bound``, the per-unit upper bound field)
    and returns one P_ref array per group. Also returns the stats it fills: step latencies,
    failed solves, droop tracking errors."""
    stats = {"latency_s": [], "failed": 0, "tracking_error_pu": []}

    def ctrl(k, t, f, sim):
        g = sim.log.groups
        gids = [p.group_id for p in sim.plants]
        cat = lambda name: np.concatenate([g[i][name][-1] for i in gids])  # noqa: E731
        p0, dt, ok, err = nm.step(cat("omega_r_pu"), cat("wind_speed_mps"), cat(baseline), cat("p_ref_pu"),
                                  sim.grid.delta_f_hz, kdf, p_hi=cat(bound) if bound else None)
        stats["latency_s"].append(dt)
        stats["failed"] += not ok
        stats["tracking_error_pu"].append(abs(err))
        out, i = {}, 0
        for p in sim.plants:
            out[p.group_id] = p0[i:i + p.n_units]
            i += p.n_units
        return out
    return ctrl, stats
