"""A plant wfc_ros did not write (issue 32): the example gateway (docs/examples/plant_gateway.py,
plain Cyclone DDS, not rclpy; a 2.0 MW make and a reheat steam grid written apart from
sim_nodes) publishes every group's state and the grid state and applies the P_ref it gets; the
identification and MPC nodes, started from their console scripts with a params file and no
model file, regulate it on online models only. Every topic is recorded (the recorder node)."""
import numpy as np
import pytest

pytest.importorskip("cyclonedds")


@pytest.mark.graph
def test_the_nodes_regulate_a_plant_they_never_saw_on_online_models(tmp_path):
    from wfc_ros.tools.external_plant import model_responses, run_external

    r = run_external(tmp_path / "run", seed=1, warmup_s=60.0, duration_s=20.0)
    m, rec = r["metrics"], r["record"]
    s = m["mpc"]
    assert rec["timeouts"] == []                              # a P_ref for every group, every step
    assert s["first_qp_step_s"] is not None and s["first_qp_step_s"] <= 60.0
    assert s["first_full_qp_step_s"] is not None               # every group modelled by the end
    assert s["models_rejected"] == 0 and s["models_accepted"] >= 3
    # the farm fell back only while no group had a model; then the QP met the droop requirement
    status = rec["mpc_status"]
    assert status and all(x["step"] * 0.1 < s["first_qp_step_s"] for x in status if x["fallback"])
    assert s["max_droop_tracking_error_pu"] < 1e-6
    # every model it published slows the rotor over 10 s; where the plant's own response is
    # clearly negative (a group the pitch does not hold), the models' gains are the plant's
    # within a factor of two
    responses = model_responses(rec)
    assert len(responses) >= s["models_accepted"] and all(model < 0 for _, _, model, _ in responses)
    for g in (2, 3):
        model, plant = [(x[2], x[3]) for x in responses if x[0] == g][-1]
        assert plant < -0.5 and 0.5 < model / plant < 2.0, (g, model, plant)
    # the group at 11 m/s crosses rated wind: the pitch holds its speed at times (a gain near 0)
    assert min(abs(p[1]["1"]) for p in rec["plant_response_10s"]) < 0.05
    assert np.isfinite(m["nadir_hz"]) and m["nadir_time_s"] > 60.5
