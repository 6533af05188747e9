"""The level rules of /diagnostics (wfc_ros.core.diagnostics), without DDS."""
from wfc_ros.core import diagnostics as dg


def test_input_levels():
    assert dg.input_status("frequency", None, 1.0).level == dg.STALE
    assert dg.input_status("frequency", 0.2, 1.0).level == dg.OK
    assert dg.input_status("frequency", 1.5, 1.0).level == dg.STALE
    s = dg.input_status("frequency", 0.2, 1.0, rejected=2, last_reason="duplicated")
    assert s.level == dg.WARN and "2 frequency sample(s) rejected" in s.message and "duplicated" in s.message


def test_controller_levels():
    assert dg.controller_status(True, "active", 10, 0, set(), 0).level == dg.OK
    assert dg.controller_status(True, "active", 0, 0, set(), 0).level == dg.OK   # waiting for samples
    assert dg.controller_status(False, "inactive", 0, 0, set(), 0).level == dg.WARN
    assert dg.controller_status(True, "active", 10, 3, {"time budget"}, 0).level == dg.WARN
    assert dg.controller_status(True, "active", 10, 10, {"no model"}, 0).level == dg.ERROR
    # a (re)started controller's first, partial period: catching up with the plant is WARN
    first = dg.controller_status(True, "active", 3, 3, {"stale measurement from groups [1]"}, 0, first=True)
    assert first.level == dg.WARN and "since the first command" in first.message
    assert dg.controller_status(True, "active", 10, 10, {"stale measurement from groups [1]"}, 0).level == dg.ERROR
    # the designed warm-up (no model yet, within model_warmup_s) is OK and says so
    warm = dg.controller_status(True, "active", 10, 10, {"no model"}, 0, warming_up=True)
    assert warm.level == dg.OK and warm.message.startswith("warm-up")
    assert dg.controller_status(True, "active", 10, 10, {"no model", "time budget"}, 0, warming_up=True).level == dg.ERROR
    assert dg.controller_status(True, "active", 10, 0, set(), 2).level == dg.WARN


def test_model_levels_and_period_counter():
    assert dg.model_status(False, None, 300).level == dg.OK          # before the first step: warm-up
    assert dg.model_status(False, None, 300, waited_s=120.0, warmup_limit_s=300.0).message.startswith("warm-up")
    late = dg.model_status(False, None, 300, waited_s=301.0, warmup_limit_s=300.0)
    assert late.level == dg.ERROR and "is the identification node running" in late.message
    assert dg.model_status(True, 10.0, 300).level == dg.OK
    assert dg.model_status(True, 400.0, 300).level == dg.WARN
    assert dg.model_status(True, 10.0, 300, rejected=1, last_reason="sizes").level == dg.WARN
    c = dg.PeriodCounter()
    c.add(2, "a")
    assert c.take() == 2 and c.take() == 0 and c.total == 2 and c.last_reason == "a"
