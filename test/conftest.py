import os
import sys
import time
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# A distinct DDS domain per test process (pytest-xdist workers included), so concurrent
# runs on one host never see each other; discovery stays on this host.
# The workers of one run share its uid and take consecutive domains from it, so they never
# meet; a run without workers takes its own from its pid.
_worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:] or 0)
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
_base = zlib.crc32(_run.encode()) if _run else os.getpid()
os.environ["ROS_DOMAIN_ID"] = str(100 + (2 * (_base % 50) + _worker) % 100)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# the pre-run models the tests fit are cached for this session only (make test shares one cache
# between its two parts), never in the user's own cache
if "WFC_MODEL_CACHE" not in os.environ:
    import tempfile
    os.environ["WFC_MODEL_CACHE"] = tempfile.mkdtemp(prefix="wfc_model_cache_")
# the DDS profile `wfc` and every node use (config/fastdds.xml), for the tests' own participants too
from wfc_ros.ros.dds_env import use_dds_profile  # noqa: E402
use_dds_profile()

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


def pytest_configure(config):
    config.addinivalue_line("markers", "graph: starts ROS nodes or a whole run in other processes (multi-process DDS)")
    config.addinivalue_line("markers", "slow: a long in-process reproduction (tens of seconds)")
    config.addinivalue_line("markers", "realtime: a graph paced by the wall clock (run alone: CPU load stalls it)")


# The longest modules first: pytest-xdist hands out whole files (--dist loadfile) in this order,
# so that no long file starts last and runs alone at the end.
LONGEST_FIRST = ("test_table1", "test_grid_andes", "test_graph", "test_paper", "test_campaign", "test_table1_ge",
                 "test_identification", "test_identify_cli", "test_replay", "test_mpc")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.module.__name__.rsplit(".", 1)[-1], len(rank)))
