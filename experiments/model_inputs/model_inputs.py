"""Does the MPC's model need the pitch or the deloading set-point as an input? (issue 14)

On the pre-run histories of the deloaded farm (config/damped_grid.yaml, 10 % reserve, the
campaign's underfrequency_120s), development seeds only, eq. (20) is fitted with the MPC's
inputs [P_ref, v], with the pitch angle added, and with the deloaded order added, each on the
window's first 80 % (alpha chosen by holdout on it for [P_ref, v], the same for all). Each is
scored on the last 20 % by 100-step lift-once predictions from a start every 2.5 s, as skill
against holding omega:
  known   the future inputs known (Table I's question);
  held    wind, pitch and deloaded order held at their values at the start, P_ref known (what
          the MPC knows when it plans: it holds the wind and has no forecast of the pitch).

    python experiments/model_inputs/model_inputs.py [--seeds 2 3 4 5 6]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from wfc_ros.core.sdmd import lift, select_alpha, truncated_least_squares  # noqa: E402
from wfc_ros.tools.campaign import load_spec, policy_scenario  # noqa: E402
from wfc_ros.tools.history import simulate_history  # noqa: E402

SPEC = ROOT / "config" / "campaigns" / "sustained.yaml"
SCENARIO = "underfrequency_120s"
VARIANTS = {"P_ref, v (the MPC's)": (), "P_ref, v, pitch": ("theta",), "P_ref, v, deloaded order": ("p_deload",)}
HORIZON, STRIDE = 100, 25


def fit_inputs(omega, U, alpha):
    """Truncated least squares of eq. (20) with inputs U (N, m), columns [P_ref, v, ...]."""
    z = lift(omega, U[:, 1], "paper", alpha)
    theta, _ = truncated_least_squares(np.hstack([z[:-1], U[:-1]]), z[1:])
    return theta[:, :z.shape[1]], theta[:, z.shape[1]:], alpha


def skill(model, omega, U, held: bool) -> float:
    """1 - mean eq.-(30) error / holding omega's, over starts every STRIDE samples."""
    A, B, alpha = model
    st = np.arange(0, len(omega) - HORIZON - 1, STRIDE)
    z = lift(omega[st], U[st, 1], "paper", alpha)
    sq, hold = np.zeros(st.size), np.zeros(st.size)
    with np.errstate(all="ignore"):
        for k in range(HORIZON):
            u = U[st + k].copy()
            if held:
                u[:, 1:] = U[st, 1:]
            z = z @ A.T + u @ B.T
            sq += (z[:, 0] - omega[st + k + 1]) ** 2
            hold += (omega[st] - omega[st + k + 1]) ** 2
    e = np.sqrt(sq)
    return float(1.0 - np.mean(np.where(np.isfinite(e), e, np.inf)) / np.mean(np.sqrt(hold)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[2, 3, 4, 5, 6])
    a = ap.parse_args()
    res = {name: {"known": [], "held": []} for name in VARIANTS}
    pitching = []
    spec = load_spec(SPEC)
    for seed in a.seeds:
        sc = policy_scenario(spec["scenarios"][SCENARIO], "droop", seed, spec["kdf_pu_per_hz"])
        for gid, (w, p, v, rec) in simulate_history(sc, record=("theta", "p_deload")).items():
            for j in range(w.shape[1]):
                n = int(0.8 * len(w))
                alpha, _ = select_alpha(w[:n, j], p[:n, j], v[:n, j], rho_max=np.inf)
                pitching.append(float(np.mean(rec["theta"][:, j] > 0.1)))
                for name, extra in VARIANTS.items():
                    U = np.column_stack([p[:, j], v[:, j], *(rec[x][:, j] for x in extra)])
                    m = fit_inputs(w[:n, j], U[:n], alpha)
                    for mode in ("known", "held"):
                        res[name][mode].append(skill(m, w[n:, j], U[n:], mode == "held"))
        print(f"seed {seed} done", file=sys.stderr, flush=True)
    print(f"\nPre-run histories of underfrequency_120s (10 % reserve), seeds {a.seeds}, {len(pitching)} windows "
          f"(one per group); pitch above 0.1 deg on {100 * np.mean(pitching):.0f} % of the samples.\n"
          f"Skill against holding omega on each window's last 20 %, 100-step lift-once predictions:\n")
    print("| inputs | future inputs known: mean / median | wind, pitch, deloaded order held: mean / median |")
    print("|---|---|---|")
    for name in VARIANTS:
        k, h = (np.array(res[name][m]) for m in ("known", "held"))
        print(f"| {name} | {k.mean():.2f} / {np.median(k):.2f} | {h.mean():.2f} / {np.median(h):.2f} |")
    base = np.array(res["P_ref, v (the MPC's)"]["held"])
    for name in list(VARIANTS)[1:]:
        d = np.array(res[name]["held"]) - base
        print(f"\n{name} minus the MPC's inputs, held, paired by window: mean {d.mean():+.3f}, "
              f"better on {int(np.sum(d > 0))} of {d.size}")


if __name__ == "__main__":
    main()
