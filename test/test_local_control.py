import numpy as np

from sim_nodes.dfig import MODE_CENTRAL, MODE_DROOP, MODE_MPPT
from sim_nodes.local_control import LocalControl


def make(**kw):
    return LocalControl(n_units=3, local_mode="droop", kdf_pu_per_hz=0.2, p_min_pu=0.1,
                        p_max_pu=1.12, command_timeout_s=0.35, **kw)


def test_local_droop_sign():
    c = make()
    mode, _, dp = c.orders(0.0, -0.3)
    assert (mode == MODE_DROOP).all()
    np.testing.assert_allclose(dp, 0.06)  # under-frequency: produce more


def test_fresh_command_overrides_and_stale_falls_back():
    c = make()
    c.accept_command(1.0, [0.5, 0.6, 0.7])
    mode, p, _ = c.orders(1.0, 0.0)
    assert (mode == MODE_CENTRAL).all()
    np.testing.assert_allclose(p, [0.5, 0.6, 0.7])
    mode, _, _ = c.orders(1.3, 0.0)  # 0.3 s old: still fresh
    assert (mode == MODE_CENTRAL).all()
    mode, _, _ = c.orders(1.4, 0.0)  # 0.4 s old: stale
    assert (mode == MODE_DROOP).all()
    assert c.counters.stale == 1


def test_future_command_not_used():
    c = make()
    c.accept_command(2.0, [0.5, 0.5, 0.5])
    mode, _, _ = c.orders(1.0, 0.0)
    assert (mode != MODE_CENTRAL).all()


def test_nan_and_inf_rejected_and_counted():
    c = make()
    reason = c.accept_command(0.0, [np.nan, np.inf, 0.5])
    assert reason
    mode, p, _ = c.orders(0.0, 0.0)
    assert list(mode) == [MODE_DROOP, MODE_DROOP, MODE_CENTRAL]
    assert np.isfinite(p).all()
    assert c.counters.rejected == 2


def test_out_of_range_clamped_and_counted():
    c = make()
    c.accept_command(0.0, [-5.0, 2.0, 0.5])
    _, p, _ = c.orders(0.0, 0.0)
    np.testing.assert_allclose(p, [0.1, 1.12, 0.5])
    assert c.counters.clamped == 2


def test_wrong_length_refused():
    c = make()
    assert c.accept_command(0.0, [0.5]) is not None
    mode, _, _ = c.orders(0.0, 0.0)
    assert (mode == MODE_DROOP).all()
    assert c.counters.wrong_shape == 1


def test_mppt_local_mode():
    c = LocalControl(n_units=2, local_mode="mppt")
    mode, _, _ = c.orders(0.0, -1.0)
    assert (mode == MODE_MPPT).all()
