import os
import sys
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
