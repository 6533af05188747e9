"""The paper's case study report: Tables II and III and the figures of Figs. 11-20."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

PAPER_NADIR_HZ = {("mppt", 0.2): 49.3, ("droop", 0.2): 49.7, ("mpc", 0.2): 49.7, ("mpc", 0.3): 49.75}
PAPER_GAMMA = {("mppt", 0.2): 2.25e-3, ("droop", 0.2): 2.29e-3, ("mpc", 0.2): 2.16e-3,
               ("mppt", 0.3): 2.25e-3, ("droop", 0.3): 2.29e-3, ("mpc", 0.3): 2.15e-3}
POLICY_NAMES = {"mppt": "MPPT", "mpc": "MPC", "droop": "local droop"}
TABLE_OF_KDF = {0.2: "II", 0.3: "III"}


def read_timeseries(path: Path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, data = rows[0], np.array(rows[1:], float)
    return {name: data[:, i] for i, name in enumerate(head)}


def nadir_text(r: dict) -> str:
    """The nadir, or the lowest frequency so far when it is the run's last sample."""
    return f"{r['nadir_hz']:.3f}" + (" (last sample: not reached)" if r.get("nadir_at_end") else "")


def ratio(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def tables(rows: list) -> str:
    """Markdown Tables II and III from run rows (policy, kdf, nadir, gamma, ...)."""
    out = []
    for kdf, name in TABLE_OF_KDF.items():
        sub = [r for r in rows if r["kdf_pu_per_hz"] == kdf]
        if not sub:
            continue
        base = next(r for r in sub if r["policy"] == "mppt")["rotor_speed_distortion_pu_per_s"]
        out += [f"Table {name}: K_df = {kdf} pu/Hz", "",
                "| policy | nadir (Hz) | paper nadir | gamma (pu/s) | vs MPPT | paper gamma | paper vs MPPT | gamma detrended (pu/s) | delivered / required at 5 s, 10 s | MPC fallbacks | max droop tracking error (pu) |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for pol in ("mppt", "mpc", "droop"):
            r = next((x for x in sub if x["policy"] == pol), None)
            if r is None:
                continue
            key = (pol, kdf)
            pg, pn = PAPER_GAMMA.get(key), PAPER_NADIR_HZ.get(key)
            g = r["rotor_speed_distortion_pu_per_s"]
            mpc = r.get("mpc") or {}
            err = mpc.get("max_droop_tracking_error_pu")
            gd = r.get("rotor_speed_distortion_detrended_pu_per_s")
            out.append(f"| {POLICY_NAMES[pol]} | {nadir_text(r)} | {pn if pn else '-'} | {g:.3e} | "
                       f"{100 * (g / base - 1):+.2f} % | {pg:.2e} | {100 * (pg / 2.25e-3 - 1):+.2f} % | "
                       f"{f'{gd:.3e}' if gd is not None else '-'} | {ratio(r.get('delivered_ratio_5s'))}, "
                       f"{ratio(r.get('delivered_ratio_10s'))} | "
                       f"{mpc.get('fallbacks', '-')} | {f'{err:.1e}' if err is not None else '-'} |")
        out.append("")
    return "\n".join(out)


def _response_panel(ax, runs: dict, kdf: float, title: str) -> None:
    """Delivered against required, as a TSO meters it (against the output before the event)."""
    styles = {"mppt": ("k", "--"), "droop": ("tab:blue", "-."), "mpc": ("tab:red", "-")}
    for (pol, k), d in runs.items():
        if k != kdf:
            continue
        m = json.loads((Path(d) / "metrics.json").read_text())
        if "response_t_s" not in m:
            continue
        c, ls = styles[pol]
        ax.plot(m["response_t_s"], m["delivered_response_mw"], color=c, ls=ls, label=f"{POLICY_NAMES[pol]} delivered")
        if pol == "droop":
            ax.plot(m["response_t_s"], m["required_response_mw"], color="0.5", lw=3, alpha=0.4,
                    label="required -K_df df W (droop run)")
    ax.set_title(title, fontsize=9)


def figures(runs: dict, out: Path) -> list:
    """runs: {(plant, policy, kdf): run dir}. Per K_df, on the first plant: frequency, farm
    power and rotor speed per group, each comparing the policies (the paper's Figs. 11-20); and
    the delivered against the required response, one panel per plant."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wfc_ros.tools.scenarios import PLANTS
    plants = list(dict.fromkeys(pl for pl, _, _ in runs))
    main = {(pol, k): d for (pl, pol, k), d in runs.items() if pl == plants[0]}
    written = []
    styles = {"mppt": ("k", "--"), "droop": ("tab:blue", "-."), "mpc": ("tab:red", "-")}
    for kdf in TABLE_OF_KDF:
        ts = {pol: read_timeseries(Path(d) / "timeseries.csv") for (pol, k), d in main.items() if k == kdf}
        if not ts:
            continue
        gids = sorted({int(c[1:].split("_")[0]) for c in next(iter(ts.values())) if c.startswith("g") and "_omega_r_pu" in c})
        panels = [("frequency_hz", "frequency [Hz]", "frequency")] + [("p_wind_mw", "farm power [MW]", "farm_power")]
        panels += [("delivered", "farm response [MW]", "response")]
        panels += [(f"g{g}_omega_r_pu", f"group {g} rotor speed [pu]", f"rotor_speed_g{g}") for g in gids]
        for col, ylabel, stem in panels:
            if col == "delivered":
                fig, axes = plt.subplots(1, len(plants), figsize=(6 * len(plants), 3.2), sharey=True, squeeze=False)
                for ax, pl in zip(axes[0], plants):
                    _response_panel(ax, {(pol, k): d for (p_, pol, k), d in runs.items() if p_ == pl}, kdf,
                                    f"farm response, K_df = {kdf} pu/Hz: {PLANTS[pl]['title']}")
                    ax.set_xlabel("time [s]")
                    ax.grid(alpha=0.3)
                    ax.legend(fontsize=8)
                axes[0][0].set_ylabel(ylabel)
            else:
                fig, ax = plt.subplots(figsize=(6, 3.2))
                for pol, d in ts.items():
                    c, ls = styles[pol]
                    ax.plot(d["t_s"], d[col], color=c, ls=ls, label=POLICY_NAMES[pol])
                ax.set_xlabel("time [s]")
                ax.set_ylabel(ylabel)
                ax.set_title(f"{ylabel.split(' [')[0]}, K_df = {kdf} pu/Hz ({PLANTS[plants[0]]['title']})", fontsize=9)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=8)
            fig.tight_layout()
            f = out / f"fig_{stem}_kdf{kdf}.png"
            fig.savefig(f, dpi=110)
            plt.close(fig)
            written.append(f.name)
    return written


def targets(rows: list) -> str:
    """The paper's closed-loop targets, each met or missed as measured (rows of one plant)."""
    def get(pol, kdf):
        return next((r for r in rows if r["policy"] == pol and r["kdf_pu_per_hz"] == kdf), None)

    def nadir_row(label, r, paper):
        at = "" if label == "MPPT" else f" at K_df {r['kdf_pu_per_hz']}"
        return (f"| {label} nadir{at}: {paper} +/- 0.05 Hz | "
                f"{r['nadir_hz']:.3f} Hz | {'yes' if abs(r['nadir_hz'] - paper) <= 0.05 else 'no'} |")
    out = ["| target | measured | met |", "|---|---|---|"]
    base = get("mppt", 0.2)
    if base is not None:
        out.append(nadir_row("MPPT", base, PAPER_NADIR_HZ[("mppt", 0.2)]))
    if get("droop", 0.2) is not None:
        out.append(nadir_row("local droop", get("droop", 0.2), PAPER_NADIR_HZ[("droop", 0.2)]))
    for kdf in TABLE_OF_KDF:
        paper_nadir = PAPER_NADIR_HZ[("mpc", kdf)]
        r = get("mpc", kdf)
        if r is None or base is None:
            continue
        out.append(nadir_row("MPC", r, paper_nadir))
        g = r["rotor_speed_distortion_pu_per_s"]
        droop = get("droop", kdf)
        if droop is not None:
            gd = droop["rotor_speed_distortion_pu_per_s"]
            out.append(f"| MPC gamma at K_df {kdf}: at most local droop's | {100 * (g / gd - 1):+.1f} % vs droop | "
                       f"{'yes' if g <= gd else 'no'} |")
        rel = g / base["rotor_speed_distortion_pu_per_s"] - 1
        want = -0.04 if kdf == 0.2 else 0.0
        label = "at least 4 % below MPPT" if kdf == 0.2 else "below MPPT"
        out.append(f"| MPC gamma at K_df {kdf}: {label} | {100 * rel:+.1f} % vs MPPT | "
                   f"{'yes' if rel <= want else 'no'} |")
        err = (r.get("mpc") or {}).get("max_droop_tracking_error_pu")
        if err is not None:
            out.append(f"| droop tracking error at K_df {kdf} < 1e-6 pu, no fallback | {err:.1e} pu, "
                       f"{r['mpc'].get('fallbacks')} fallbacks | {'yes' if err < 1e-6 and not r['mpc'].get('fallbacks') else 'no'} |")
    return "\n".join(out) + "\n"


def why_ge_differs(rows: list) -> str:
    """Two or three sentences, from the measured rows, on why local droop's nadir moves on GE's
    speed controller."""
    def get(plant, pol):
        return next((r for r in rows if r["plant"] == plant and r["policy"] == pol and r["kdf_pu_per_hz"] == 0.2), None)
    p, g = get("paper", "droop"), get("ge", "droop")
    if p is None or g is None:
        return ""
    return (f"Why local droop's nadir moves: on GE's controller the droop offset is added to the order of a PI "
            f"torque loop on omega_g - omega_ref(P_e). As the support slows the rotor, that loop lowers the order "
            f"again within seconds, so 5 s after the event the farm delivers {ratio(g['delivered_ratio_5s'])} of "
            f"the requirement at K_df 0.2, against {ratio(p['delivered_ratio_5s'])} on the paper's plant, whose "
            f"order P_MPPT(omega_r) falls only as fast as the rotor slows. Local droop's nadir is "
            f"{g['nadir_hz']:.3f} Hz there, against {p['nadir_hz']:.3f} Hz on the paper's plant.\n")


def write_report(rows: list, runs: dict, out: Path) -> str:
    """rows: one per (plant, policy, K_df); runs: {(plant, policy, kdf): run dir}."""
    from wfc_ros.tools.scenarios import PLANTS
    plants = list(dict.fromkeys(r["plant"] for r in rows))
    md = ["# Paper case study: MPPT, MPC and local droop at K_df 0.2 and 0.3", "",
          "Every run went through the ROS graph unless its path says in-process "
          f"({', '.join(sorted({r.get('path', '?') for r in rows}))}). Seed, scenario and parameters: "
          "each run's folder (params.yaml, metrics.json, bag/).", "",
          "gamma is eq. (31) with absolute increments from the load step on; detrended: about each "
          "unit's own linear trend over that window. Delivered / required: the farm's output against "
          "its output before the event, over -K_df delta_f W, 5 s and 10 s after the event.", ""]
    for plant in plants:
        sub = [r for r in rows if r["plant"] == plant]
        md += [f"## On {PLANTS[plant]['title']}", "", f"{PLANTS[plant]['what']}.", "", tables(sub),
               "Targets:", "", targets(sub)]
        if plant == "ge":
            md += [why_ge_differs(rows)]
    figs = figures(runs, out)
    md += [f"## Figures (the set of the paper's Figs. 11-20, on {PLANTS[plants[0]]['title']}; the response on "
           f"{' and '.join(PLANTS[p]['title'] for p in plants)})", ""]
    md += [f"![{f}]({f})" + "\n" for f in figs]
    text = "\n".join(md)
    (out / "results.md").write_text(text)
    (out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    return text
