"""The plant of the paper's case study on a ROS install: grid + three turbine groups.

    ros2 launch wfc_ros paper_case.launch.py [params_file:=...]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default = os.path.join(get_package_share_directory("wfc_ros"), "config", "paper_case.yaml")
    params = LaunchConfiguration("params_file")
    nodes = [Node(package="wfc_ros", executable="grid_node", name="grid", parameters=[params])]
    for gid in (1, 2, 3):
        nodes.append(Node(package="wfc_ros", executable="turbine_group_node",
                          name=f"turbine_group_{gid}", parameters=[params]))
    return LaunchDescription([DeclareLaunchArgument("params_file", default_value=default)] + nodes)
