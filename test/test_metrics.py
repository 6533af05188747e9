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


def test_second_dip_time_and_depth_below_the_pre_event_frequency():
    """The dip after the first recovery peak: its time, and its depth below the frequency just
    before the event (0 when it stays above it)."""
    from wfc_ros.core.metrics import frequency_metrics
    t = 0.1 * np.arange(601)
    f = np.full(t.size, 50.0)
    f[(t >= 0.5)] = 49.6                            # the nadir ...
    f[(t >= 5.0)] = 49.95                           # ... the recovery peak ...
    f[(t >= 20.0)] = 49.7                           # ... and the second dip, at 20 s
    f[(t >= 30.0)] = 49.8
    m = frequency_metrics(t, f, 0.5)
    assert m["second_dip_hz"] == pytest.approx(49.7) and m["second_dip_time_s"] == pytest.approx(20.0)
    assert m["second_dip_depth_hz"] == pytest.approx(0.3)
    f2 = np.where(t >= 20.0, 50.05, f)               # a "dip" that stays above 50 Hz after a peak above
    f2[(t >= 5.0) & (t < 20.0)] = 50.2
    assert frequency_metrics(t, f2, 0.5)["second_dip_depth_hz"] == 0.0


def test_units_the_event_took_below_omega_min_and_the_rotors_recovery():
    """Counted in turbines: a unit at or above omega_min before the event that goes below it
    after (its time below, the longest), apart from one already below it; the support energy of
    the first 10 s and the time the farm's mean rotor speed is back at its pre-event speed."""
    dt, n = 0.1, 301
    t = dt * np.arange(n)
    log = RunLog(dt, event_time_s=1.0, kdf_pu_per_hz=0.2)
    w = np.ones((n, 3))
    w[:, 0] = np.where((t > 2.0) & (t <= 4.0), 0.68, 0.72)       # 2 s below omega_min
    w[:, 1] = 0.69                                                 # below it from the start
    dip = (t > 1.0) & (t < 11.0)
    w[:, 2] = np.where(dip, 1.0 - 0.09 * np.sin(np.pi * (t - 1.0) / 10.0), 1.0)
    p = np.where(t > 1.0, 110.0, 100.0)                            # 10 MW delivered from the event on
    for k in range(n):
        log.add_grid(t[k], 50.0 if t[k] < 1.0 else 49.9, p[k])
        log.add_group(1, {name: (w[k] if name == "omega_r_pu" else np.ones(3)) for name in GROUP_FIELDS})
    log.unit_rating_mw[1], log.turbines_per_unit[1], log.omega_min_pu[1] = 75.0, 10, 0.7
    m = run_metrics(log)
    assert m["units_at_underspeed_protection"] == 10          # one unit of 10 turbines
    assert m["underspeed_protection_longest_s"] == pytest.approx(2.0)
    assert m["underspeed_protection_turbine_s"] == pytest.approx(20.0)
    assert m["units_below_omega_min_before_event"] == 10
    assert m["support_energy_10s_mj"] == pytest.approx(10.0 * 10.0)   # 10 MW over 10 s
    # the farm's mean is lowest at 4 s, and back within 0.005 pu once 0.03 sin(pi (t - 1) / 10)
    # is below it: 9.47 s after the event
    assert m["rotor_speed_recovery_time_s"] == pytest.approx(9.5, abs=0.051)
    assert m["rotor_speed_pre_event_pu"] == pytest.approx((0.72 + 0.69 + 1.0) / 3)
