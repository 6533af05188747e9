"""What `ros2 lifecycle` and `ros2 param` do, for a machine without ros2cli: the standard
lifecycle_msgs and rcl_interfaces services of a running node."""
from __future__ import annotations

import time

import yaml

TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
GOAL_STATE = {"configure": "inactive", "activate": "active", "deactivate": "inactive",
              "cleanup": "unconfigured", "shutdown": "finalized"}


class OperatorError(RuntimeError):
    pass


class Session:
    """One short-lived ROS context for the calls of one operator command."""

    def __init__(self, timeout_s: float = 5.0):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.timeout_s = timeout_s
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node(f"wfc_operator_{int(time.time() * 1e3) % 100000}", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.clients = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        import rclpy
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

    def call(self, srv_type, service: str, request, attempts: int = 1):
        """Call a service; a response lost before the service matched our reply reader (a
        known race right after discovery) is retried when ``attempts`` > 1 (idempotent calls)."""
        cli = self.clients.get(service)
        if cli is None:
            cli = self.clients[service] = self.node.create_client(srv_type, service)
            if not cli.wait_for_service(timeout_sec=self.timeout_s):
                raise OperatorError(f"service {service} not available after {self.timeout_s:g} s "
                                    "(is the node running, on this ROS_DOMAIN_ID?)")
        for _ in range(attempts):
            fut = cli.call_async(request)
            end = time.monotonic() + self.timeout_s / attempts
            while not fut.done() and time.monotonic() < end:
                self.ex.spin_once(timeout_sec=0.05)
            if fut.done():
                return fut.result()
            cli.remove_pending_request(fut)
        raise OperatorError(f"{service}: no response after {self.timeout_s:g} s")

    # -- lifecycle ------------------------------------------------------------------------
    def lifecycle_state(self, node: str) -> str:
        from lifecycle_msgs.srv import GetState
        return self.call(GetState, f"/{node}/get_state", GetState.Request(), attempts=3).current_state.label

    def lifecycle_transition(self, node: str, transition: str) -> str:
        """Request a transition by label; returns the new state, OperatorError if refused."""
        from lifecycle_msgs.srv import ChangeState
        if transition not in TRANSITIONS:
            raise OperatorError(f"unknown transition {transition!r} (one of {', '.join(TRANSITIONS)})")
        before = self.lifecycle_state(node)
        req = ChangeState.Request()
        req.transition.label = transition
        try:
            ok = self.call(ChangeState, f"/{node}/change_state", req).success
        except OperatorError:
            ok = None  # no response: the state tells whether it happened
        after = self.lifecycle_state(node)
        if ok is None:
            ok = after == GOAL_STATE[transition] and after != before
        if not ok:
            raise OperatorError(f"{node}: transition '{transition}' refused in state '{before}' (now '{after}')")
        return after

    # -- parameters -----------------------------------------------------------------------
    def param_get(self, node: str, name: str):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=[name]), attempts=3)
        if not res.values or res.values[0].type == 0:
            raise OperatorError(f"{node}: no parameter '{name}'")
        return parameter_value_to_python(res.values[0])

    def param_set(self, node: str, name: str, text: str):
        """Set a parameter from its YAML text (as `ros2 param set` does); OperatorError with
        the node's reason if it refuses. Setting a value is idempotent, so it is retried."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        value = yaml.safe_load(text)
        try:
            msg = Parameter(name, value=value).to_parameter_msg()
        except (TypeError, ValueError) as exc:
            raise OperatorError(f"{name}: cannot send {text!r}: {exc}") from None
        res = self.call(SetParameters, f"/{node}/set_parameters", SetParameters.Request(parameters=[msg]),
                        attempts=3)
        r = res.results[0]
        if not r.successful:
            raise OperatorError(f"{node}: {name} = {text} refused: {r.reason}")
        return value
