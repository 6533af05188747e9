"""The ARX predictor on delay coordinates (wfc_ros.core.arx): exact on data it can represent,
consistent under feedback where a one-delay fit is not, and its delays chosen by validation."""
import numpy as np
import pytest

from wfc_ros.core.arx import ArxModel, fit_arx, select_arx
from wfc_ros.core.models import holdout_score, response_at


def _arx_data(a, b, c, d, n, rng, noise=0.0):
    """omega from a known ARX driven by random P_ref and wind (oldest-first delays)."""
    L = len(a)
    p = 0.6 + 0.1 * rng.standard_normal(n)
    v = 9.0 + rng.standard_normal(n)
    w = np.ones(n)
    for k in range(L - 1, n - 1):
        i = k - np.arange(L)
        w[k + 1] = a @ w[i] + b @ p[i] + c @ v[i] + d + noise * rng.standard_normal()
    return w, p, v


def test_fit_recovers_a_known_arx_and_its_step_response():
    rng = np.random.default_rng(0)
    a, b, c = np.array([1.2, -0.25, 0.03]), np.array([-0.004, -0.006, 0.001]), np.array([0.001, 0.0, -0.0005])
    w, p, v = _arx_data(a, b, c, 0.015, 3000, rng)
    m = fit_arx(w, p, v, 3)
    for got, want in ((m.a, a), (m.b, b), (m.c, c)):
        np.testing.assert_allclose(got, want, atol=1e-8)
    assert m.d == pytest.approx(0.015, abs=1e-7) and m.residual_rms < 1e-10 and m.spectral_radius < 1.0
    # the step response is the predictions' difference with P_ref moved, from any state
    u = np.column_stack([p[2000:2100], v[2000:2100]])
    past = np.column_stack([p[1998:2000], v[1998:2000]])
    moved = u.copy()
    moved[:, 0] += 0.05
    dw = m.predict(w[1998:2001], past, moved) - m.predict(w[1998:2001], past, u)
    np.testing.assert_allclose(dw, 0.05 * m.step_response(100), atol=1e-12)
    # and it predicts the recorded omega exactly
    np.testing.assert_allclose(m.predict(w[1998:2001], past, u), w[2001:2101], atol=1e-8)


def test_one_delay_step_response_is_analytic():
    m = ArxModel(1, np.array([0.98]), np.zeros(1), np.array([-0.01]), 0.3)
    k = np.arange(1, 51)
    np.testing.assert_allclose(m.step_response(50), -0.01 * (1 - 0.98 ** k) / 0.02, rtol=1e-12)


def test_delays_carry_the_converters_lag_under_feedback():
    """A rotor-like integrator x+ = x - 0.01 (p_e - 0.6) whose electrical power lags its order
    (p_e+ = 0.7 p_e + 0.3 P), under a feedback P = 0.6 + 5 (x - 1) + r with a small exogenous r:
    the kind of history the identification sees. It is an exact ARX with two delays, and the fit
    finds its 10-step response, -0.01 (10 - (1 - 0.7^10) / 0.3) per pu. One delay cannot carry
    the lag, and its response is off by more than 5 %."""
    rng = np.random.default_rng(3)
    n = 3000
    x, pe, p = np.ones(n), np.full(n, 0.6), np.full(n, 0.6)
    for k in range(n - 1):
        p[k] = 0.6 + 5.0 * (x[k] - 1.0) + 0.02 * rng.standard_normal()
        x[k + 1] = x[k] - 0.01 * (pe[k] - 0.6)
        pe[k + 1] = 0.7 * pe[k] + 0.3 * p[k]
    v = 9.0 + rng.standard_normal(n)
    want = -0.01 * (10 - (1 - 0.7 ** 10) / 0.3)
    two, one = fit_arx(x, p, v, 2), fit_arx(x, p, v, 1)
    assert two.step_response(10)[-1] == pytest.approx(want, rel=1e-6)
    np.testing.assert_allclose(two.a, [1.7, -0.7], atol=1e-8)
    assert abs(one.step_response(10)[-1] / want - 1.0) > 0.05


def test_window_and_delays_are_chosen_by_holdout_on_the_latest_samples():
    """Data from an ARX with five delays: among 1, 2 and 5 delays the holdout picks 5. When the
    gain halves 700 samples before the end, the window that starts after the change wins
    and the model is refitted on the latest samples, holdout included."""
    rng = np.random.default_rng(1)
    a = np.array([0.9, 0.05, 0.02, 0.01, 0.005])
    b = np.array([0.0, -0.002, -0.004, -0.003, -0.001])
    w, p, v = _arx_data(a, b, np.zeros(5), 0.015, 3000, rng, noise=1e-5)
    m, scores = select_arx(w, p, v, windows=(600,), lags=(1, 2, 5))
    assert m.lags == 5 and set(scores) == {(600, 1), (600, 2), (600, 5), (2700, 1), (2700, 2), (2700, 5)}
    assert scores[(2700, 5)] < min(scores[(2700, 1)], scores[(2700, 2)])
    assert m.window == 3000 and m.n_samples == 3000 - 5     # the whole history won: refitted on all of it
    assert holdout_score(fit_arx(w[:2700], p[:2700], v[:2700], 5), w[2696:], p[2696:], v[2696:]) \
        == pytest.approx(scores[(2700, 5)], rel=1e-12)
    # the gain halves 700 samples before the end: a 300-sample window, wholly after it, wins
    w2, p2, v2 = _arx_data(a, 0.5 * b, np.zeros(5), 0.015, 700, rng, noise=1e-5)
    w2 += w[-1] - w2[5]
    W, P, V = (np.concatenate([x[:-1], y[5:]]) for x, y in ((w, w2), (p, p2), (v, v2)))
    m, scores = select_arx(W, P, V, windows=(300,), lags=(5,))
    assert m.window == 300 and scores[(300, 5)] < scores[(len(W) - 300, 5)]
    np.testing.assert_allclose(m.b, 0.5 * b, atol=1e-4)   # the old gain is 5e-4 to 2e-3 away


def test_bad_windows_are_refused_with_a_reason():
    rng = np.random.default_rng(2)
    w, p, v = _arx_data(np.array([0.9]), np.array([-0.01]), np.zeros(1), 0.1, 200, rng)
    with pytest.raises(ValueError, match="too short to choose the ARX window and delays"):
        select_arx(w[:150], p[:150], v[:150])
    with pytest.raises(ValueError, match="too short to choose the ARX window and delays"):
        select_arx(w, p, v, holdout_steps=100)       # no 10 s prediction fits in it
    with pytest.raises(ValueError, match="window too short"):
        fit_arx(w[:20], p[:20], v[:20], 10)
    with pytest.raises(ValueError, match="lags must be >= 1"):
        fit_arx(w, p, v, 0)
    with pytest.raises(ValueError, match="segments longer than"):
        fit_arx(w, p, v, 5, segments=[(0, 3), (10, 13)])


def test_the_state_space_form_predicts_what_the_arx_predicts():
    """What the MPC condenses (A, B on the delay state) gives the ARX's own predictions."""
    rng = np.random.default_rng(4)
    a, b, c = np.array([1.2, -0.25, 0.03]), np.array([-0.004, -0.006, 0.001]), np.array([0.001, 0.0, -0.0005])
    w, p, v = _arx_data(a, b, c, 0.015, 500, rng)
    for L in (1, 3, 6):
        m = fit_arx(w, p, v, L)
        assert m.A.shape == (3 * L - 1, 3 * L - 1) and m.B.shape == (3 * L - 1, 2)
        k0 = 300
        z = ArxModel.states([m], w[k0::-1][None], v[k0::-1][None], p[k0 - 1::-1][None])[0]
        u = np.column_stack([p[k0:k0 + 50], v[k0:k0 + 50]])
        out = []
        for k in range(50):
            z = m.A @ z + m.B @ u[k]
            out.append(z[0])
        want = m.predict(w[k0 - L + 1:k0 + 1], np.column_stack([p[k0 - L + 1:k0], v[k0 - L + 1:k0]]), u)
        np.testing.assert_allclose(out, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(m.predict_many(w, p, v, np.array([k0]), u[:, None, :])[:, 0], want, rtol=0, atol=0)
        assert response_at(m) == pytest.approx(m.step_response(100)[-1], rel=1e-12)
        assert m.step_response_10s == m.step_response(100)[-1]


def test_the_recursive_arx_equals_the_batch_fit_of_its_window():
    """RecursiveArx over a sliding window of 1000 pairs gives the batch fit of the latest 1000 + L
    samples; a gap restarts its delays, and pairs never straddle it."""
    from wfc_ros.core.arx import RecursiveArx
    from wfc_ros.tools.table1 import draw_scenarios, simulate
    sc = draw_scenarios(1, seed=4, steps=3000)
    w, p = simulate(sc)
    w, p, v = w[:, 0], p[:, 0], sc.v_mps[:, 0]
    L = 10
    rec = RecursiveArx(L, window=1000)
    for k in range(3000):
        rec.add(w[k], p[k], v[k])
    got, want = rec.model(), fit_arx(w[-1000 - L:], p[-1000 - L:], v[-1000 - L:], L)
    assert rec.n_pairs == 1000 and got.n_samples == want.n_samples == 1000
    np.testing.assert_allclose(got.step_response(100), want.step_response(100), rtol=1e-6, atol=1e-9)
    u = np.column_stack([p[2000:2100], v[2000:2100]])
    past = np.column_stack([p[2000 - L + 1:2000], v[2000 - L + 1:2000]])
    np.testing.assert_allclose(got.predict(w[2000 - L + 1:2001], past, u),
                               want.predict(w[2000 - L + 1:2001], past, u), rtol=0, atol=1e-7)
    assert got.residual_rms == pytest.approx(want.residual_rms, rel=1e-3)
    # a gap: the next L samples only refill the delays
    rec = RecursiveArx(L, window=5000)
    for k in range(1500):
        rec.add(w[k], p[k], v[k])
    rec.reset_segment()
    for k in range(1600, 3000):
        rec.add(w[k], p[k], v[k])
    seg = fit_arx(np.r_[w[:1500], w[1600:]], np.r_[p[:1500], p[1600:]], np.r_[v[:1500], v[1600:]], L,
                  segments=[(0, 1500), (1500, 2900)])
    assert rec.n_pairs == seg.n_samples == (1500 - L) + (1400 - L)
    np.testing.assert_allclose(rec.model().step_response(100), seg.step_response(100), rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="window too short"):
        RecursiveArx(L, window=100).model()


def _two_regime_data(n, rng, blocks):
    """A rotor-like unit whose transition from k to k+1 depends on the pitch at k: with the pitch
    at fine pitch (0 deg) it integrates the P_ref offset, x+ = x - 0.01 (P - 0.6); with the pitch
    loop on (5 deg) that loop holds the speed near 1.2 pu, x+ = 0.9 x + 0.12 - 0.002 (P - 0.6).
    blocks: the pitch per sample, in runs."""
    pitch = np.concatenate([np.full(length, deg) for length, deg in blocks])[:n]
    p = 0.6 + 0.05 * rng.standard_normal(n)
    v = 9.0 + rng.standard_normal(n)
    x = np.full(n, 1.1)
    for k in range(n - 1):
        x[k + 1] = (0.9 * x[k] + 0.12 - 0.002 * (p[k] - 0.6)) if pitch[k] > 0.1 else x[k] - 0.01 * (p[k] - 0.6)
    return x, p, v, pitch


def test_given_the_pitch_the_arx_is_fitted_on_the_current_regime_only():
    """One fixed response curve cannot be right in both regimes: fitted on all rows, the 10 s
    response lies between them. Given the pitch, select_arx fits the rows of the latest sample's
    regime and gets that regime's exact response (-0.01 per step and pu with the pitch off, the
    pitch loop's -0.002 (1 - 0.9^k) / 0.1 with it on); with too few rows of the regime it fits
    all of them and says so (regime '')."""
    rng = np.random.default_rng(5)
    k = np.arange(1, 101)
    on_curve, off_curve = -0.002 * (1 - 0.9 ** k) / 0.1, -0.01 * k
    for last_deg, want, name in ((5.0, on_curve, "pitch_on"), (0.0, off_curve, "pitch_off")):
        w, p, v, pitch = _two_regime_data(3000, rng, [(500, 0.0), (500, 5.0)] * 2 + [(500, 0.0), (500, last_deg)])
        m, _ = select_arx(w, p, v, windows=(3000,), lags=(1, 2), pitch_deg=pitch)
        assert m.regime == name
        np.testing.assert_allclose(m.step_response(100), want, rtol=1e-6, atol=1e-9)
        mixed, _ = select_arx(w, p, v, windows=(3000,), lags=(1, 2))
        assert mixed.regime == "" and abs(mixed.step_response(100)[-1] / want[-1] - 1.0) > 0.2
    # the latest regime began 200 samples ago: fewer than REGIME_MIN_ROWS rows of it
    w, p, v, pitch = _two_regime_data(3000, rng, [(2800, 0.0), (200, 5.0)])
    assert select_arx(w, p, v, windows=(3000,), lags=(1,), pitch_deg=pitch)[0].regime == ""
    with pytest.raises(ValueError, match="pitch_deg has"):
        select_arx(w, p, v, pitch_deg=pitch[:-1])


def test_the_recursive_arx_of_one_regime_equals_the_batch_fit_of_its_rows():
    """RecursiveArx with a regime keeps only the pairs whose row ends in a sample of that regime,
    over the same sliding window of samples as fit_arx's keep; the model says its regime, and
    a model file with an unknown regime is refused."""
    from wfc_ros.core.arx import RecursiveArx, pitch_regime
    rng = np.random.default_rng(6)
    w, p, v, pitch = _two_regime_data(3000, rng, [(350, 0.0), (250, 5.0)] * 5)
    w = w + 1e-4 * rng.standard_normal(3000)    # not exact: the two fits must agree on noise too
    L, W = 5, 1200
    rec = RecursiveArx(L, window=W - L, regime="pitch_on")
    for i in range(3000):
        rec.add(w[i], p[i], v[i], pitch[i])
    keep = pitch_regime(pitch[-W:])
    want = fit_arx(w[-W:], p[-W:], v[-W:], L, keep=keep)
    got = rec.model()
    assert got.regime == "pitch_on" and got.window == W
    assert got.n_samples == want.n_samples == int(np.count_nonzero(keep[L - 1:-1]))
    np.testing.assert_allclose(got.step_response(100), want.step_response(100), rtol=1e-6, atol=1e-9)
    d = got.to_dict()
    assert ArxModel.from_dict(d).regime == "pitch_on"
    d["regime"] = "feathered"
    with pytest.raises(ValueError, match="unknown pitch regime"):
        ArxModel.from_dict(d)
    with pytest.raises(ValueError, match="unknown pitch regime"):
        RecursiveArx(L, regime="on")


def test_for_control_the_best_candidate_that_slows_the_rotor_is_chosen():
    """The input gain turns around 700 samples before the end (a plant no MPC should believe):
    the 300-sample window after the turn predicts the holdout best, and select_arx picks it; for
    the MPC (for_control) the best-scoring candidate whose 10 s response to more P_ref is
    negative wins instead, the whole history here; with no such candidate it says so."""
    rng = np.random.default_rng(8)
    a = np.array([0.9, 0.05, 0.02, 0.01, 0.005])
    b = np.array([0.0, -0.002, -0.004, -0.003, -0.001])
    w, p, v = _arx_data(a, b, np.zeros(5), 0.015, 3000, rng, noise=1e-5)
    w2, p2, v2 = _arx_data(a, -b, np.zeros(5), 0.015, 700, rng, noise=1e-5)
    w2 += w[-1] - w2[5]
    W, P, V = (np.concatenate([x[:-1], y[5:]]) for x, y in ((w, w2), (p, p2), (v, v2)))
    best, scores = select_arx(W, P, V, windows=(300,), lags=(5,))
    assert best.window == 300 and best.step_response(100)[-1] > 0
    m, same = select_arx(W, P, V, windows=(300,), lags=(5,), for_control=True)
    assert same == scores and m.window == len(W) and m.step_response(100)[-1] < 0
    with pytest.raises(ValueError, match="none of the 2 ARX candidates is fit for control"):
        select_arx(w2[5:], p2[5:], v2[5:], windows=(300,), lags=(5,), for_control=True)


def test_for_control_given_the_inertia_a_candidate_beyond_its_bound_is_not_chosen():
    """A unit answering -0.01 pu per step and pu of P_ref is a rotor of H omega = 5 s: with the
    unit's H given as 20 s (omega_min 1 pu) its bound, e t / (2 H omega_min), is 0.0068 per step,
    so no candidate is fit for control; with H 4.5 s every one is within it."""
    rng = np.random.default_rng(12)
    w, p, v = _arx_data(np.array([1.0]), np.array([-0.01]), np.zeros(1), 0.006, 3000, rng, noise=1e-5)
    with pytest.raises(ValueError, match="within what the inertia allows"):
        select_arx(w, p, v, windows=(1200,), lags=(1, 2), for_control=True, inertia_s=20.0, omega_min_pu=1.0)
    m, _ = select_arx(w, p, v, windows=(1200,), lags=(1, 2), for_control=True, inertia_s=4.5, omega_min_pu=0.7)
    assert m.step_response(100)[-1] == pytest.approx(-1.0, rel=0.05)
