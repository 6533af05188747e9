"""SDMD library mechanics (issue 3, in progress): least squares, recursion, cleaning, files."""
import json

import numpy as np
import pytest

from wfc_ros.core.models import RHO_MAX, holdout_score
from wfc_ros.core.sdmd import (OBSERVABLE_SETS, RCOND, RecursiveSdmd, SdmdModel, alpha_candidates,
                               clean_samples, fit, lift, refine_multistep, regressors,
                               select_alpha, select_method)


def data(n=3000, seed=0):
    """A mildly nonlinear rotor held near 1 pu by a speed feedback, excited by P_ref steps."""
    rng = np.random.default_rng(seed)
    v = 9.0 + 1.5 * np.sin(np.arange(n) / 97.0) + np.cumsum(0.02 * rng.standard_normal(n))
    w = np.empty(n)
    p = np.empty(n)
    w[0] = 1.0
    for k in range(n):
        pm = 0.0016 * v[k] ** 3 * np.exp(-0.3 * v[k] / w[k])
        p[k] = pm + 0.2 * (w[k] - 1.0) + 0.08 * np.sign(np.sin(k / 29.0)) + 0.01 * rng.standard_normal()
        if k + 1 < n:
            w[k + 1] = w[k] + 0.1 * (pm - p[k]) / (2 * 4.95 * w[k])
    return w, p, v


@pytest.mark.parametrize("obs", sorted(OBSERVABLE_SETS))
def test_lift_layout(obs):
    z = lift([1.1], [8.0], obs, 0.2)
    assert z.shape == (1, 5)
    assert z[0, 0] == 1.1 and z[0, 1] == pytest.approx(1 / 8.0) and z[0, 4] == pytest.approx(1.21)


def test_fit_is_the_least_squares_solution():
    w, p, v = data()
    X, Y = regressors(w, p, v, "paper", 0.02)
    # untruncated: the plain least-squares solution of eq. (20)
    m = fit(w, p, v, "paper", 0.02, rcond=1e-12)
    theta, *_ = np.linalg.lstsq(X, Y, rcond=None)
    np.testing.assert_allclose(np.hstack([m.A, m.B]), theta.T, rtol=1e-6, atol=1e-9)
    assert m.n_samples == len(w) - 1
    # default: truncated SVD of the unit-norm columns, as documented
    s = np.linalg.norm(X, axis=0)
    sol, *_ = np.linalg.lstsq(X / s, Y, rcond=RCOND)
    d = fit(w, p, v, "paper", 0.02)
    np.testing.assert_allclose(np.hstack([d.A, d.B]), (sol / s[:, None]).T, rtol=1e-8, atol=1e-12)


def test_alpha_by_holdout_on_the_window_only():
    w, p, v = data(3000)
    alpha, scores = select_alpha(w, p, v, "paper")
    assert alpha in scores and scores[alpha] == min(scores.values()) and np.isfinite(scores[alpha])
    assert np.allclose(sorted(scores), sorted(alpha_candidates(w[:2400], v[:2400], "paper")))
    m = fit(w, p, v, "paper")  # alpha=None: the same selection, then a fit on the whole window
    assert m.alpha == alpha and m.spectral_radius <= RHO_MAX
    with pytest.raises(ValueError, match="too short"):
        select_alpha(w[:150], p[:150], v[:150])


def test_ill_conditioned_data_gives_a_finite_truncated_model():
    n = 1000  # no excitation at all: constant wind and P_ref, rotor at rest at 1 pu
    m = fit(np.ones(n), np.full(n, 0.5), np.full(n, 9.0), "paper", 0.02)
    assert m.condition > 1e12
    assert np.isfinite(m.A).all() and np.isfinite(m.B).all()
    np.testing.assert_allclose(m.predict(1.0, 9.0, np.tile([0.5, 9.0], (100, 1))), 1.0, atol=1e-9)


def test_recursive_window_matches_batch_refit():
    w, p, v = data(4000)
    rec = RecursiveSdmd("paper", 0.02, window=1500)
    for k in range(len(w)):
        rec.add(w[k], p[k], v[k])
    assert rec.n_pairs == 1500
    batch = fit(w[-1501:], p[-1501:], v[-1501:], "paper", 0.02)
    u = np.column_stack([p[-100:], v[-100:]])
    a = rec.model().predict(w[-101], v[-101], u)
    b = batch.predict(w[-101], v[-101], u)
    np.testing.assert_allclose(a, b, rtol=1e-6)


def test_forgetting_weights_recent_data():
    w, p, v = data(2000)
    rec = RecursiveSdmd("paper", 0.02, forgetting=0.999)
    for k in range(len(w)):
        rec.add(w[k], p[k], v[k])
    assert np.isfinite(rec.model().A).all()
    with pytest.raises(ValueError):
        RecursiveSdmd(forgetting=1.5)


def test_clean_samples_rejects_and_splits():
    t = np.arange(20) * 0.1
    w = np.full(20, 1.0)
    p = np.full(20, 0.5)
    v = np.full(20, 9.0)
    w[3] = np.nan          # non-finite
    v[7] = 0.0             # wind at zero
    p[9] = 50.0            # out of range
    t[12] = t[11]          # duplicated stamp
    t[15:] += 1.0          # a gap
    r = clean_samples(t, w, p, v)
    assert (r.rejected_nonfinite, r.rejected_wind, r.rejected_range, r.rejected_stamp, r.gaps) == (1, 1, 1, 1, 1)
    inside = {i for a, b in r.segments for i in range(a, b)}
    assert not inside & {3, 7, 9, 12}
    assert all(np.all(np.diff(t[a:b]) > 0) for a, b in r.segments)


def test_model_round_trip_and_bad_files(tmp_path):
    w, p, v = data(500)
    m = fit(w, p, v, "inverse", 0.37)
    f = tmp_path / "m.json"
    m.save(f)
    m2 = SdmdModel.load(f)
    np.testing.assert_array_equal(m.A, m2.A)
    assert m2.observables == "inverse" and m2.alpha == 0.37
    d = json.loads(f.read_text())
    d["observable_exprs"] = ["1/v", "w/v", "exp(-a*w)", "w^3"]
    (tmp_path / "other.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match="other.json: observables"):
        SdmdModel.load(tmp_path / "other.json")
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(ValueError, match="broken.json: cannot read"):
        SdmdModel.load(tmp_path / "broken.json")
    d = json.loads(f.read_text())
    d["A"] = [[1, 2], [3, 4]]
    (tmp_path / "shape.json").write_text(json.dumps(d))
    with pytest.raises(ValueError, match="A must be 5x5"):
        SdmdModel.load(tmp_path / "shape.json")


@pytest.mark.slow
def test_fit_for_control_has_a_stable_a_and_the_physical_input_sign():
    from wfc_ros.core.sdmd import fit_for_control
    from wfc_ros.tools.table1 import draw_scenarios, simulate
    sc = draw_scenarios(2, seed=7, steps=3000)
    w, p = simulate(sc)
    for j in range(2):
        m = fit_for_control(w[:, j], p[:, j], sc.v_mps[:, j])
        assert m.spectral_radius <= RHO_MAX
        assert m.B[0, 0] < 0  # more electrical power slows the rotor


def test_multistep_sensitivities_are_the_derivatives_of_the_prediction():
    from wfc_ros.core.sdmd import _jacobian, _normal_equations, _trajectory
    rng = np.random.default_rng(3)
    theta = np.hstack([0.9 * np.eye(5) + 0.02 * rng.standard_normal((5, 5)), 0.1 * rng.standard_normal((5, 2))])
    z0, U = rng.standard_normal((4, 5)), rng.standard_normal((30, 4, 2))
    X, y = _trajectory(theta, z0, U)
    z = z0.copy()
    for k in range(30):                      # the plain recursion of eq. (29)
        z = z @ theta[:, :5].T + U[k] @ theta[:, 5:].T
        np.testing.assert_allclose(y[k], z[:, 0], rtol=1e-12)
    J = _jacobian(theta, X)
    for a, c in ((0, 0), (1, 2), (4, 4), (0, 5), (4, 6)):  # entries of A and of B
        e = np.zeros_like(theta)
        e[a, c] = 1e-6
        dy = (_trajectory(theta + e, z0, U)[1] - _trajectory(theta - e, z0, U)[1]) / 2e-6   # central differences
        np.testing.assert_allclose(dy, J[a, :, :, c], rtol=1e-5, atol=1e-8)
    r = rng.standard_normal(y.shape)
    G, g = _normal_equations(J, r)
    Jm = J.transpose(1, 2, 0, 3).reshape(-1, 35)
    np.testing.assert_allclose(G, Jm.T @ Jm, rtol=1e-12)
    np.testing.assert_allclose(g, Jm.T @ r.ravel(), rtol=1e-12)


def test_levenberg_marquardt_recovers_a_model_from_its_own_predictions():
    from wfc_ros.core.sdmd import _trajectory, levenberg_marquardt
    rng = np.random.default_rng(4)
    true = np.hstack([0.95 * np.eye(5) + 0.01 * rng.standard_normal((5, 5)), 0.1 * rng.standard_normal((5, 2))])
    z0, U = rng.standard_normal((40, 5)), rng.standard_normal((50, 40, 2))
    Y = _trajectory(true, z0, U)[1]
    start = true + 0.003 * rng.standard_normal(true.shape)
    theta, costs = levenberg_marquardt(start, z0, U, Y, iterations=50)
    assert all(b < a for a, b in zip(costs, costs[1:]))      # every accepted step lowers the cost
    assert costs[-1] < 1e-12 * costs[0]
    np.testing.assert_allclose(_trajectory(theta, z0, U)[1], Y, atol=1e-7)


def test_multistep_fit_lowers_the_horizon_error_it_minimises():
    w, p, v = data(3000)
    ls = fit(w, p, v, "paper", 0.02)
    ms = refine_multistep(ls, w, p, v)
    assert ms.method == "multistep" and ls.method == "paper" and ms.alpha == ls.alpha
    before, after = holdout_score(ls, w, p, v), holdout_score(ms, w, p, v)
    assert after < 0.9 * before  # on its own data, the objective it minimises (up to the stride)
    assert fit(w, p, v, "paper", 0.02, method="multistep").A == pytest.approx(ms.A)
    with pytest.raises(ValueError, match="unknown fit method"):
        fit(w, p, v, "paper", 0.02, method="newton")
    with pytest.raises(ValueError, match="longer than 100"):
        refine_multistep(ls, w[:100], p[:100], v[:100])


def test_method_chosen_by_validation_on_the_held_back_end_of_the_window():
    w, p, v = data(3000)
    best, scores = select_method(w, p, v, "paper", 0.02)
    assert set(scores) == {"paper", "multistep"} and scores[best] == min(scores.values())
    # each score is the method's fit on the first 80 % scored on the last 20 %, nothing else
    for name, score in scores.items():
        m = fit(w[:2400], p[:2400], v[:2400], "paper", 0.02, method=name)
        assert score == pytest.approx(holdout_score(m, w[2400:], p[2400:], v[2400:]))
    # the held-back end decides: change only it, and the scores change; the fits do not
    w2 = w.copy()
    w2[2400:] += 0.01 * np.sin(np.arange(600) / 7.0)
    _, scores2 = select_method(w2, p, v, "paper", 0.02)
    assert scores2 != scores
    with pytest.raises(ValueError, match="too short to validate"):
        select_method(w[:200], p[:200], v[:200], "paper", 0.02)


def test_model_files_carry_the_fit_method(tmp_path):
    w, p, v = data(3000)
    m = fit(w, p, v, "paper", 0.02, method="multistep")
    m.save(tmp_path / "m.json")
    assert SdmdModel.load(tmp_path / "m.json").method == "multistep"
    d = json.loads((tmp_path / "m.json").read_text())
    del d["method"]  # a file from before the field: eq. (20)
    assert SdmdModel.from_dict(d).method == "paper"
    d["method"] = "magic"
    with pytest.raises(ValueError, match="unknown fit method 'magic'"):
        SdmdModel.from_dict(d)
