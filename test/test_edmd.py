"""EDMD-101 benchmark of Table I, cross-checked against pykoop on the same dictionary and data."""
import numpy as np
import pytest

from wfc_ros.core.edmd import fit_edmd, lift_rbf
from wfc_ros.tools.table1 import draw_scenarios, simulate

pykoop = pytest.importorskip("pykoop")
pytestmark = pytest.mark.slow     # the 101-dimensional fits


@pytest.fixture(scope="module")
def history():
    sc = draw_scenarios(2, seed=3, steps=2100)
    w, p = simulate(sc)
    return w[:, 0], p[:, 0], sc.v_mps[:, 0]


def test_dimension_is_101(history):
    w, p, v = history
    m = fit_edmd(w[:2000], p[:2000], v[:2000])
    assert m.dim == 101 and m.B.shape == (101, 2)
    z = m.lift(w[:3], v[:3])
    np.testing.assert_array_equal(z[:, 0], w[:3])  # omega is the first observable


def test_same_dictionary_as_pykoop_rbf_lifting(history):
    w, p, v = history
    m = fit_edmd(w[:2000], p[:2000], v[:2000])
    x = np.column_stack([w, v]) / m.scale
    lf = pykoop.RbfLiftingFn(rbf="gaussian", centers=pykoop.DataCenters(m.centers), shape=m.shape)
    lf.fit(x, n_inputs=0, episode_feature=False)
    theirs = lf.transform(x)          # [x_omega, x_v, rbf_1..100]
    ours = lift_rbf(w, v, m.centers, m.scale, m.shape)
    np.testing.assert_allclose(ours[:, 1:], theirs[:, 2:], rtol=1e-12, atol=1e-14)


def test_predictions_agree_with_pykoop_edmd(history):
    w, p, v = history
    n = 2000
    m = fit_edmd(w[:n], p[:n], v[:n])
    z = m.lift(w[:n], v[:n])
    data = np.hstack([z, np.column_stack([p[:n], v[:n]])])
    q = n - 1
    reg = pykoop.Edmd(alpha=m.ridge * q)  # pykoop adds alpha I / q to the Gram matrix
    reg.fit(data, n_inputs=2, episode_feature=False)
    theta = reg.coef_.T                   # z_k+1 = theta [z_k; u_k]
    k0 = n - 1
    u = np.column_stack([p[k0:k0 + 100], v[k0:k0 + 100]])
    ours = m.predict(w[k0], v[k0], u)
    zk = m.lift([w[k0]], [v[k0]])[0]
    theirs = np.empty(100)
    for k in range(100):
        zk = theta @ np.concatenate([zk, u[k]])
        theirs[k] = zk[0]
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)
    assert np.max(np.abs(ours - w[n:n + 100])) < 0.05  # and both actually predict the plant
