"""A run on the plant wfc_ros did not write: the example gateway (docs/examples/plant_gateway.py,
plain Cyclone DDS, its own turbine make and reheat steam grid) as a separate process, regulated
by the identification and MPC nodes started from their console scripts with a params file and
no model files (online models only), every topic recorded by the recorder node; or, for the
baseline on the same wind, the gateway alone on its local droop (recorded too).

The gateway lives in the source tree (docs/examples), not in the installed package.
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

from wfc_ros.tools.graph import NODE_MODULES, Children

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
GATEWAY = EXAMPLES / "plant_gateway.py"
GROUP_IDS = [1, 2, 3]


def console_script(name: str) -> str:
    """The installed console script: beside this Python (a venv's bin/), else on PATH."""
    here = Path(sys.executable).parent / name
    return str(here) if here.exists() else (shutil.which(name) or name)


def controller_params(kdf_pu_per_hz: float = 0.2, identification: dict | None = None, mpc: dict | None = None) -> dict:
    """The params file an integrator writes for the plant: the group ids, the step, K_df, the
    MPC joining at once (no model is on its way). Nothing else: every other value is a default."""
    shared = {"dt_s": 0.1, "group_ids": GROUP_IDS}
    return {"identification": {**shared, **(identification or {})},
            "mpc": {**shared, "autostart": True, "kdf_pu_per_hz": kdf_pu_per_hz, "model_wait_s": 0.0, **(mpc or {})}}


def run_external(out: Path, seed: int = 1, warmup_s: float = 60.0, duration_s: float = 30.0, controller: bool = True,
                 kdf_pu_per_hz: float = 0.2, identification: dict | None = None, mpc: dict | None = None,
                 timeout_s: float = 600.0) -> dict:
    """One run; returns {"metrics": the bag's metrics (wfc bag metrics), "record": the gateway's
    JSON record, "bag": its path}. Raises RuntimeError (with the logs' tails) if a process fails."""
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.ros.params_file import write_params_file
    from wfc_ros.tools import bag_tools

    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    sections = controller_params(kdf_pu_per_hz, identification, mpc) if controller else {}
    sections["recorder"] = {"bag_path": str(out / "bag")}
    pf = out / "params.yaml"
    write_params_file(pf, sections)
    record = out / "gateway.json"
    cmd = [sys.executable, str(GATEWAY), "--domain", os.environ.get("ROS_DOMAIN_ID", "0"), "--out", str(record),
           "--seed", str(seed), "--warmup", str(warmup_s), "--duration", str(duration_s), "--kdf", str(kdf_pu_per_hz)]
    if controller:
        cmd += ["--grid-readers", "2", "--state-readers", "3"]     # the MPC and the recorder; + identification
    else:
        # paced: a recorder reading faster than 10 steps per wall-clock second never falls a
        # reader history (1000 samples) behind
        cmd += ["--local", "--grid-readers", "1", "--state-readers", "1", "--period-s", "0.005"]
    names = ["identification", "mpc"] if controller else []
    with Children(out / "logs") as ch:
        for name in names:   # console scripts, as an integrator starts them
            ch.start(name, [console_script(f"{name}_node"), "--ros-args", "--params-file", str(pf)])
        rec = ch.start("recorder", [sys.executable, "-m", NODE_MODULES["recorder"], "--ros-args", "--params-file",
                                    str(pf), "-r", "__node:=recorder"])
        gw = ch.start("gateway", cmd)
        end = time.monotonic() + timeout_s
        while gw.poll() is None and time.monotonic() < end:
            dead = [n for n, c in ch.dead() if n != "gateway"]
            if dead:
                break
            time.sleep(0.2)
        if gw.poll() is None or gw.returncode != 0:
            tails = {n: (out / "logs" / f"{n}.log").read_text()[-2000:] for n in ["gateway", *names, "recorder"]}
            raise RuntimeError(f"external plant run failed (gateway {gw.poll()}): {json.dumps(tails, indent=1)}")
        time.sleep(1.5)      # the recorder's last flush
        rec.send_signal(2)
        rec.wait(timeout=20)
    bag = read_bag(out / "bag")
    return {"metrics": bag_tools.metrics(bag), "record": json.loads(record.read_text()), "bag": out / "bag"}


def model_responses(record: dict) -> list:
    """[group, t_s, the model's 10 s response, the plant's at the probe before it] per model the
    identification node published (the gateway read them)."""
    from types import SimpleNamespace

    from wfc_ros.core.models import response_at
    from wfc_ros.ros.convert import model_from_msg
    probes = record["plant_response_10s"]
    out = []
    for m in record["models"]:
        msg = SimpleNamespace(**{"residual_rms_pu": 0.0, "recent_rmse_pu": 0.0, "window_samples": 0,
                                 "condition": 0.0, "spectral_radius": 0.0, "samples_rejected": 0, "gaps": 0, **m,
                                 "header": SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0))})
        model = model_from_msg(msg)
        before = [p for p in probes if p[0] <= m["t_s"] + 1e-9]
        plant = before[-1][1][str(m["group_id"])] if before else None
        out.append([m["group_id"], m["t_s"], response_at(model), plant])
    return out
