import os
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# A distinct DDS domain per test process (pytest-xdist workers included), so concurrent
# runs on one host never see each other; discovery stays on this host.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
os.environ["ROS_DOMAIN_ID"] = str(100 + (os.getpid() + int(_worker[2:] or 0)) % 100)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

PAPER_CASE = ROOT / "config" / "paper_case.yaml"


@pytest.fixture
def paper_case():
    return PAPER_CASE


def wait_for(pred, timeout_s, what):
    """Poll pred() every 0.1 s; AssertionError naming ``what`` after timeout_s."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")
