"""The one statistics module: Student-t intervals on a mean, a paired and an unpaired difference."""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sst

from wfc_ros.core.stats import ci95, half_width, mean_half_width, paired_ci95, welch_ci95

ROOT = Path(__file__).resolve().parent.parent


def test_student_t_on_a_known_sample_and_not_the_normal_rule():
    mean, ci = ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and ci == pytest.approx([2.0 - 4.3027 / math.sqrt(3), 2.0 + 4.3027 / math.sqrt(3)], rel=1e-4)
    assert ci95([5.0]) == (5.0, None) and math.isnan(half_width([5.0]))
    # with 5 seeds t is 2.776: 1.42 times the normal 1.96
    x = np.array([1.0, 2.0, 4.0, 3.0, 0.5])
    assert half_width(x) / (1.96 * x.std(ddof=1) / math.sqrt(5)) == pytest.approx(2.7764 / 1.96, rel=1e-4)


def test_paired_and_welch_intervals_against_scipy():
    rng = np.random.default_rng(3)
    a, b = rng.normal(1.0, 1.0, 12), rng.normal(0.5, 2.0, 9)
    d, ci = welch_ci95(a, b)
    ref = sst.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert d == pytest.approx(a.mean() - b.mean()) and ci == pytest.approx([ref.low, ref.high], rel=1e-9)
    c = a[:9] + rng.normal(0.1, 0.1, 9)
    d, ci = paired_ci95(c, a[:9])
    ref = sst.ttest_rel(c, a[:9]).confidence_interval(0.95)
    assert ci == pytest.approx([ref.low, ref.high], rel=1e-9)
    with pytest.raises(ValueError, match="same shape"):
        paired_ci95(a, b)


def test_no_other_interval_rule_in_the_tree():
    """No campaign, bench script or experiment computes its own normal-approximation interval,
    nor defines a ci95 of its own beside the one in wfc_ros/core/stats.py."""
    hits = []
    for folder in ("wfc_ros", "sim_nodes", "bench", "experiments"):
        for f in (ROOT / folder).rglob("*.py"):
            text = f.read_text()
            if re.search(r"1\.96\s*\*", text) or (re.search(r"def \w*ci95\(", text) and f.name != "stats.py"):
                hits.append(str(f.relative_to(ROOT)))
    assert hits == []


def test_mean_and_half_width_for_the_tables():
    x = [1.0, 2.0, 4.0, 3.0, 0.5]
    assert mean_half_width(x) == (pytest.approx(2.1), pytest.approx(half_width(x)))
