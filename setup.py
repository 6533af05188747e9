from glob import glob

from setuptools import setup

package_name = "wfc_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=["wfc_ros", "wfc_ros.core", "wfc_ros.ros", "wfc_ros.tools", "sim_nodes"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="wfc_ros developers",
    maintainer_email="wfc@example.com",
    description="Data-driven MPC for DFIG wind farm primary frequency regulation on ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "wfc = wfc_ros.tools.cli:main",
            "grid_node = sim_nodes.grid_node:main",
            "turbine_group_node = sim_nodes.turbine_group_node:main",
            "identification_node = wfc_ros.ros.identification_node:main",
            "mpc_node = wfc_ros.ros.mpc_node:main",
            "recorder_node = wfc_ros.ros.recorder_node:main",
            "fault_node = wfc_ros.ros.fault_node:main",
            "view_node = wfc_ros.ros.view_node:main",
        ],
    },
)
