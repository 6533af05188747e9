"""The DDS settings the graph runs with, set in the environment before any participant exists
(no rclpy import here: the CLI calls it first)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

DDS_PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def use_dds_profile(environ=os.environ) -> str | None:
    """Point Fast DDS at the project's profile (config/fastdds.xml: reliable writers' heartbeat
    every 100 ms) unless a profile is set already; before rclpy.init. Returns the file set."""
    if any(environ.get(v) for v in DDS_PROFILE_VARS):
        return None
    for base in (Path(__file__).resolve().parents[2] / "config", Path(sys.prefix) / "share" / "wfc_ros" / "config"):
        if (base / "fastdds.xml").is_file():
            environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(base / "fastdds.xml")
            return environ["FASTRTPS_DEFAULT_PROFILES_FILE"]
    return None
