"""The one model interface (wfc_ros.core.models): the for-control check and the holdout score
written once, model files of every kind, and a new kind added with one class and one
registration, used by the registry, the pre-run models, the MPC beside SDMD and ARX units,
and the model message."""
import numpy as np
import pytest

from wfc_ros.core import models
from wfc_ros.core.models import RHO_MAX, holdout_score, unfit_for_control
from wfc_ros.core.sdmd import SdmdModel


class ToyModel:
    """A kind for this test only: omega_k+1 = a omega_k + b P_ref,k + c v_k + d, state [omega, 1]."""
    FORMAT = "test.toy/1"
    ONLINE_METHOD = ""
    history_steps = 1
    state_key = ("toy",)

    def __init__(self, a, b, c, d, dt_s=0.1, method="toy"):
        self.a, self.b, self.c, self.d, self.dt_s, self.method = a, b, c, d, dt_s, method
        self.residual_rms, self.n_samples, self.condition = float("nan"), 0, float("nan")

    @property
    def A(self):
        return np.array([[self.a, self.d], [0.0, 1.0]])

    @property
    def B(self):
        return np.array([[self.b, self.c], [0.0, 0.0]])

    @classmethod
    def states(cls, units, omega, v, p_before):
        return np.column_stack([omega[:, 0], np.ones(len(omega))])

    def predict_many(self, omega, p_ref, v, starts, u):
        x, out = omega[starts].astype(float), np.empty(u.shape[:2])
        for k in range(u.shape[0]):
            x = self.a * x + self.b * u[k, :, 0] + self.c * u[k, :, 1] + self.d
            out[k] = x
        return out

    def predict_at(self, omega, p_ref, v, k0, u, relift=False):
        return self.predict_many(omega, p_ref, v, np.array([k0]), np.asarray(u, float)[:, None, :])[:, 0]

    def header(self):
        return {"observables": "toy", "observable_exprs": ["1"], "alpha": float("nan"), "delays": 0}

    @classmethod
    def from_state_space(cls, A, B, header, dt_s, where="<model>", **info):
        return cls(A[0, 0], B[0, 0], B[0, 1], A[0, 1], dt_s, info.get("method", "toy"))

    def describe(self):
        return "toy"

    def to_dict(self):
        return {"format": self.FORMAT, "a": self.a, "b": self.b, "c": self.c, "d": self.d, "dt_s": self.dt_s}

    @classmethod
    def from_dict(cls, d, where="<model>"):
        return cls(d["a"], d["b"], d["c"], d["d"], d["dt_s"])


def fit_toy(omega, p_ref, v, dt_s=0.1, pitch_deg=None, for_control=False, observables="paper"):
    X = np.column_stack([omega[:-1], p_ref[:-1], v[:-1], np.ones(len(omega) - 1)])
    a, b, c, d = np.linalg.lstsq(X, omega[1:], rcond=None)[0]
    return ToyModel(a, b, c, d, dt_s)


@pytest.fixture
def toy():
    models.register_kind(ToyModel)
    models.register_fitter("toy", ToyModel, fit_toy, "toy", doc="a test kind")
    yield ToyModel
    models.KINDS.pop(ToyModel.FORMAT)
    models.FITTERS.pop("toy")


def toy_data(n=3000, seed=5, a=0.995, b=-0.004, c=0.0005, d=0.0008):
    rng = np.random.default_rng(seed)
    p, v = 0.5 + 0.1 * rng.standard_normal(n), 9 + rng.standard_normal(n)
    w = np.empty(n)
    w[0] = 1.0
    for k in range(n - 1):
        w[k + 1] = a * w[k] + b * p[k] + c * v[k] + d
    return w, p, v


def test_the_for_control_check_is_one_rule_for_every_kind():
    """Stable (spectral radius <= RHO_MAX) and more P_ref slows the rotor over 10 s."""
    A, B = 0.9 * np.eye(5), np.zeros((5, 2))
    B[0, 0] = -0.01
    assert unfit_for_control(SdmdModel(A, B)) == ""
    B2 = B.copy()
    B2[0, 0] = 0.01
    assert unfit_for_control(SdmdModel(A, B2)) == ("0.5 s response to more P_ref is +0.041 pu/pu (it does not slow the "
                                                   "rotor); 10 s response to more P_ref is +0.1 pu/pu (it does not slow the rotor)")
    A2 = A.copy()
    A2[1, 1] = 1.05
    assert unfit_for_control(SdmdModel(A2, B)) == f"spectral radius 1.05 > {RHO_MAX}"
    assert unfit_for_control(SdmdModel(A2, B2)).count(";") == 2
    A2[1, 1] = np.nan
    assert unfit_for_control(SdmdModel(A2, B)) == "non-finite A or B"
    # the same rule on an ARX: its A holds the delay lines
    from wfc_ros.core.arx import ArxModel
    good = ArxModel(2, np.array([0.6, 0.3]), np.zeros(2), np.array([-0.01, -0.002]), 0.0)
    assert unfit_for_control(good) == ""
    bad = ArxModel(2, np.array([0.6, 0.3]), np.zeros(2), np.array([0.01, 0.0]), 0.0)
    assert "does not slow the rotor" in unfit_for_control(bad)


def test_a_model_must_slow_the_rotor_at_once_and_over_the_horizon():
    """A model that slows the rotor, then gives the step back (a pitch loop), is refused, as is
    one that is slow at 10 s but speeds the rotor up at first."""
    from wfc_ros.core.arx import ArxModel
    # omega_k+1 = 1.6 omega_k - 0.64 omega_k-1 - 0.01 P_k + 0.0102 P_k-1: slows, then overshoots
    back = ArxModel(2, np.array([1.6, -0.64]), np.zeros(2), np.array([-0.01, 0.0102]), 0.0)
    r = models.step_response(back, 100)
    assert r[4] < 0 < r[-1]
    assert unfit_for_control(back).startswith("10 s response to more P_ref is +")
    first_up = ArxModel(2, np.array([0.9, 0.0]), np.zeros(2), np.array([0.02, -0.021]), 0.0)
    r = models.step_response(first_up, 100)
    assert r[4] > 0 > r[-1]
    assert unfit_for_control(first_up).startswith("0.5 s response to more P_ref is +")


def test_the_inertia_bounds_a_models_gain():
    """|response| <= e t / (2 H omega_min) at every step of the horizon (response_bound_pu)."""
    from wfc_ros.core.arx import ArxModel
    assert models.response_bound_pu(10.0, 5.0, 0.7) == pytest.approx(np.e * 10 / 7)
    A, B = 0.9 * np.eye(5), np.zeros((5, 2))
    B[0, 0] = -0.01               # 10 s response -0.1 pu/pu: far inside H = 5 s's bound
    assert unfit_for_control(SdmdModel(A, B), inertia_s=5.0, omega_min_pu=0.7) == ""
    # a tenfold gain at once: -0.2 pu/pu after 0.1 s against a bound of 0.039
    fast = ArxModel(1, np.array([0.5]), np.zeros(1), np.array([-0.2]), 0.0)
    why = unfit_for_control(fast, inertia_s=5.0, omega_min_pu=0.7)
    assert why.startswith("response -0.2 pu/pu after 0.1 s is beyond what the inertia allows (0.0388 pu/pu, H 5 s)")
    assert unfit_for_control(fast) == ""        # H not known: no bound


def test_a_new_kind_is_one_class_and_one_registration(toy, tmp_path):
    w, p, v = toy_data()
    m = models.fitter("toy").fit(w, p, v)
    assert (m.a, m.b, m.c, m.d) == pytest.approx((0.995, -0.004, 0.0005, 0.0008), abs=1e-9)
    assert "toy" in models.fitter_names() and models.kind_of_method("toy") is ToyModel
    assert unfit_for_control(m) == "" and holdout_score(m, w, p, v) < 1e-9
    assert "does not slow the rotor" in unfit_for_control(ToyModel(0.99, 0.01, 0.0, 0.0))
    f = tmp_path / "toy.json"
    models.save_model(m, f)
    back = models.load_model(f)
    assert isinstance(back, ToyModel) and back.b == m.b
    with pytest.raises(ValueError, match="not a wfc_ros model"):
        models.model_from_dict({"format": "nothing/1"}, "x")


def test_a_new_kind_in_the_mpc_beside_sdmd_and_arx_units(toy):
    """FarmMpc takes any kind: its condensed maps from A and B, its state from the history by the
    kind's states(); the toy unit's predicted omega is its own prediction under the planned P_ref."""
    from wfc_ros.core.arx import fit_arx
    from wfc_ros.core.mpc import MPC_PARAMS, FarmMpc
    from wfc_ros.core.params import spec, validate
    from wfc_ros.core.sdmd import fit
    w, p, v = toy_data(3100)
    toy_m = fit_toy(w, p, v)
    sd = fit(w, p, v, "paper", 0.05)
    ax = fit_arx(w, p, v, 3)
    # a generous time budget: a cold first solve on a loaded machine would fall back (the path is tested)
    mpc = FarmMpc(np.full(3, 75.0), 0.1, 1.12, 0.7, 1.3, 0.045,
                  validate({"time_budget_s": 1.0}, spec(MPC_PARAMS), "test"))
    for i, m in enumerate((toy_m, sd, ax)):
        mpc.set_model(i, m)
    for k in range(2990, 3000):
        mpc.observe(np.full(3, w[k]), np.full(3, v[k]), np.full(3, p[k - 1]))
    res = mpc.step(np.full(3, w[3000]), np.full(3, v[3000]), np.full(3, 0.5), np.full(3, 0.5), -0.05, 0.2)
    assert res.fallback == "" and abs(res.tracking_error_pu) < 1e-9
    P = res._prediction[5][0] @ mpc.M.T
    want = toy_m.predict_at(w, p, v, 3000, np.column_stack([P, np.full(mpc.T, v[3000])]))
    np.testing.assert_allclose(res.predicted_omega_pu[0], want, rtol=0, atol=1e-9)


def test_a_new_kind_as_pre_run_models_and_in_the_model_message(toy):
    from wfc_ros.core.identification import GroupIdentifier, IDENT_PARAMS
    from wfc_ros.core.params import spec, validate
    from wfc_ros.ros.convert import model_from_msg, model_msg
    from wfc_ros.tools.history import history_models
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario("config/paper_case.yaml")
    ms = history_models(sc, 120.0, per_unit=False, method="toy")
    assert all(isinstance(ms[g][0], ToyModel) for g in (1, 2, 3))
    msg = model_msg(1, ms[1][0], GroupIdentifier(validate({}, spec(IDENT_PARAMS), "t")), 0)
    back = model_from_msg(msg)
    assert isinstance(back, ToyModel) and back.b == ms[1][0].b and msg.method == "toy"
