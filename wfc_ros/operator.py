"""What `ros2 lifecycle` and `ros2 param` do, for a machine without ros2cli: the standard
lifecycle_msgs and rcl_interfaces services of a running node."""
from __future__ import annotations

import time

import yaml

TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")


class OperatorError(RuntimeError):
    pass


def _call(srv_type, service: str, request, timeout_s: float):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node(f"wfc_operator_{int(time.time() * 1e3) % 100000}", context=ctx)
    try:
        cli = node.create_client(srv_type, service)
        if not cli.wait_for_service(timeout_sec=timeout_s):
            raise OperatorError(f"service {service} not available after {timeout_s:g} s "
                                "(is the node running, on this ROS_DOMAIN_ID?)")
        fut = cli.call_async(request)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        if not fut.done():
            raise OperatorError(f"{service}: no response after {timeout_s:g} s")
        return fut.result()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def lifecycle_state(node: str, timeout_s: float = 5.0) -> str:
    from lifecycle_msgs.srv import GetState
    return _call(GetState, f"/{node}/get_state", GetState.Request(), timeout_s).current_state.label


def lifecycle_transition(node: str, transition: str, timeout_s: float = 5.0) -> str:
    """Request a transition by label; returns the new state, OperatorError if refused."""
    from lifecycle_msgs.srv import ChangeState
    if transition not in TRANSITIONS:
        raise OperatorError(f"unknown transition {transition!r} (one of {', '.join(TRANSITIONS)})")
    req = ChangeState.Request()
    req.transition.label = transition
    before = lifecycle_state(node, timeout_s)
    ok = _call(ChangeState, f"/{node}/change_state", req, timeout_s).success
    after = lifecycle_state(node, timeout_s)
    if not ok:
        raise OperatorError(f"{node}: transition '{transition}' refused in state '{before}' (now '{after}')")
    return after


def param_get(node: str, name: str, timeout_s: float = 5.0):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    req = GetParameters.Request(names=[name])
    res = _call(GetParameters, f"/{node}/get_parameters", req, timeout_s)
    if not res.values or res.values[0].type == 0:
        raise OperatorError(f"{node}: no parameter '{name}'")
    return parameter_value_to_python(res.values[0])


def param_set(node: str, name: str, text: str, timeout_s: float = 5.0):
    """Set a parameter from its YAML text (as `ros2 param set` does); OperatorError with the
    node's reason if it refuses."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    value = yaml.safe_load(text)
    try:
        msg = Parameter(name, value=value).to_parameter_msg()
    except (TypeError, ValueError) as exc:
        raise OperatorError(f"{name}: cannot send {text!r}: {exc}") from None
    res = _call(SetParameters, f"/{node}/set_parameters", SetParameters.Request(parameters=[msg]), timeout_s)
    r = res.results[0]
    if not r.successful:
        raise OperatorError(f"{node}: {name} = {text} refused: {r.reason}")
    return value
