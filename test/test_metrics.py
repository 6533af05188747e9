"""Run metrics that cannot be cut short, and support as a TSO meters it (synthetic run logs)."""
import numpy as np
import pytest

from wfc_ros.core.metrics import run_metrics
from wfc_ros.core.runlog import GROUP_FIELDS, RunLog


def make_log(f_hz, omega, p_wind_mw, event_time_s=0.5, kdf=0.2, rating_mw=75.0, dt=0.1):
    log = RunLog(dt, event_time_s=event_time_s, kdf_pu_per_hz=kdf)
    for k, (f, p) in enumerate(zip(f_hz, p_wind_mw)):
        log.add_grid(k * dt, f, p)
    log.unit_rating_mw[1], log.turbines_per_unit[1] = rating_mw, 50
    for w in omega:
        log.add_group(1, {name: np.array([w]) for name in GROUP_FIELDS})
    return log


def test_a_nadir_on_the_last_sample_is_flagged():
    n = 101
    falling = 50.0 - 0.01 * np.arange(n)
    m = run_metrics(make_log(falling, np.ones(n), np.full(n, 100.0)))
    assert m["nadir_at_end"] and m["nadir_time_s"] == pytest.approx(10.0)
    dip = 50.0 - 0.3 * np.sin(np.linspace(0, np.pi, n))
    assert not run_metrics(make_log(dip, np.ones(n), np.full(n, 100.0)))["nadir_at_end"]


def test_gamma_starts_at_the_event_and_the_pre_event_value_is_kept_apart():
    n = 101
    omega = np.ones(n)
    omega[:4] = [1.0, 1.01, 1.0, 1.01]              # large increments before the event (0.5 s)
    omega[4:] = 1.0 - 0.001 * np.arange(n - 4)      # from the last sample before it: 0.01 pu/s down
    m = run_metrics(make_log(np.full(n, 50.0), omega, np.full(n, 100.0)))
    assert m["rotor_speed_distortion_pu_per_s"] == pytest.approx(0.01, rel=1e-9)
    assert m["rotor_speed_distortion_pre_event_pu_per_s"] == pytest.approx(0.1, rel=1e-9)
    assert m["rotor_speed_distortion_from_s"] == pytest.approx(0.4)
    # a straight deceleration is no distortion about its own trend
    assert m["rotor_speed_distortion_detrended_pu_per_s"] < 1e-9


def test_delivered_response_is_metered_against_the_output_before_the_event():
    n, rating = 401, 75.0
    t = 0.1 * np.arange(n)
    f = np.where(t >= 0.5, 49.8, 50.0)              # delta_f -0.2 Hz from the event on
    required = 0.2 * 0.2 * rating                   # -K_df df W = 3 MW
    p = np.where(t >= 0.5, 100.0 + required * np.clip((t - 0.5) / 10.0, 0, 1), 100.0)
    m = run_metrics(make_log(f, np.ones(n), p, rating_mw=rating))
    assert m["delivered_ratio_5s"] == pytest.approx(0.5, abs=1e-9)
    assert m["delivered_ratio_10s"] == pytest.approx(1.0, abs=1e-9)
    assert m["delivered_ratio_30s"] == pytest.approx(1.0, abs=1e-9)
    short = run_metrics(make_log(f[:101], np.ones(101), p[:101], rating_mw=rating))
    assert short["delivered_ratio_5s"] == pytest.approx(0.5, abs=1e-9)
    assert short["delivered_ratio_10s"] is None       # 10.5 s is past the end of a 10 s run
    assert short["required_response_mw"][-1] == pytest.approx(required)


def test_frequency_recovery_metrics_on_a_known_signal():
    """A damped swing about 49.9 Hz: half-period decay 0.4, so the swing ratio is 0.4; the
    second dip is the first minimum after the recovery peak; the settling time is when the
    envelope falls inside 20 mHz."""
    from wfc_ros.core.metrics import frequency_metrics
    t = 0.1 * np.arange(1201)
    zeta_decay = np.log(0.4) / 10.0                     # amplitude x0.4 every 10 s (half period)
    s = np.clip(t - 0.5, 0, None)
    f = np.where(t < 0.5, 50.0, 49.9 - 0.5 * np.exp(zeta_decay * s) * np.cos(np.pi * s / 10.0))
    m = frequency_metrics(t, f, 0.5)
    assert m["max_swing_ratio"] == pytest.approx(0.4, abs=0.01)
    assert m["qss_frequency_hz"] == pytest.approx(49.9, abs=1e-3)
    second = (s > 12.0) & (s < 28.0)                   # the minimum after the peak near s = 10 s
    assert m["second_dip_hz"] == pytest.approx(f[second].min(), abs=1e-9)
    # envelope 0.5 * 0.4^(s/10) < 0.02 from s = 35.1 s on; the cosine's zero crossings make it earlier
    assert 20.0 < m["settling_time_s"] <= 35.2
    assert m["max_rocof_hz_per_s"] == pytest.approx(6.0)   # the 0.6 Hz jump at the event, in 0.1 s
