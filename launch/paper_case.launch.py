"""The whole graph of the paper's case study on a ROS install: the grid, the turbine groups,
the identification node, the managed MPC node and the recorder, all reading one params file.

    ros2 launch wfc_ros paper_case.launch.py [params_file:=...] [bag_path:=...] [record:=true]

This is what `wfc up` does here (where launch is not available), minus the initial models
from pre-run history: give `initial_model_files` in the params file's identification section
(e.g. fitted by `wfc identify` on a recorded bag), or the identification node fits them
online and the MPC uses the droop allocation until they arrive. The MPC node is a lifecycle
node started with autostart; `ros2 lifecycle set /mpc deactivate` hands the turbines back to
their local mode after their P_ref timeout.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node

from wfc_ros.tools.graph import RESTART_BACKOFF_S, startup_counts

GROUP_IDS = (1, 2, 3)  # the paper's three groups; keep equal to the params file's group_ids
# Controller-side nodes are respawned when they die, as `wfc up` restarts them (the turbines run
# their local mode meanwhile); the plant nodes are the simulation and are not.
RESPAWN = {"respawn": True, "respawn_delay": RESTART_BACKOFF_S}


def graph_nodes(context):
    """The nodes, with the start-up counts `wfc up` sets: the grid takes its first step once
    every group, the MPC and the recorder read /grid/state, and each group announces itself
    once the grid, the identification node, the MPC and the recorder read its state."""
    params = LaunchConfiguration("params_file").perform(context)
    record = LaunchConfiguration("record").perform(context).lower() in ("true", "1")
    grid_min, group_min = startup_counts(len(GROUP_IDS), ["identification", "mpc"] + ["recorder"] * record)
    nodes = [Node(package="wfc_ros", executable="turbine_group_node", name=f"turbine_group_{g}",
                  parameters=[params, {"min_subscribers": group_min}], output="screen") for g in GROUP_IDS]
    nodes += [
        Node(package="wfc_ros", executable="identification_node", name="identification",
             parameters=[params], output="screen", **RESPAWN),
        LifecycleNode(package="wfc_ros", executable="mpc_node", name="mpc", namespace="",
                      parameters=[params, {"autostart": True}], output="screen", **RESPAWN),
    ]
    if record:
        nodes.append(Node(package="wfc_ros", executable="recorder_node", name="recorder",
                          parameters=[params, {"bag_path": LaunchConfiguration("bag_path").perform(context),
                                               "append": True}],   # a respawned recorder adds a split
                          output="screen", **RESPAWN))
    nodes.append(Node(package="wfc_ros", executable="grid_node", name="grid",
                      parameters=[params, {"min_subscribers": grid_min}], output="screen"))
    return nodes


def generate_launch_description():
    default = os.path.join(get_package_share_directory("wfc_ros"), "config", "paper_case.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default, description="scenario params file"),
        DeclareLaunchArgument("bag_path", default_value="", description="bag directory ('' = bag_<UTC time>)"),
        DeclareLaunchArgument("record", default_value="true", description="start the recorder"),
        OpaqueFunction(function=graph_nodes),
    ])
