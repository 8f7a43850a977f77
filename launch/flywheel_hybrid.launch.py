"""ROS 2 launch file (for a full ROS install) starting the same graph as `flywheel-hybrid launch`.

    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py driveline:=hybrid cycle:=ece15
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py lockstep:=false          # real time
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py plant:=false             # no simulator:
        # a vehicle-bus bridge publishes `measurement` and consumes `actuator_command` instead

Every node reads the same parameter files as the batch runner (config/*.yaml).
Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in the environment that runs it.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PARAM_FILES = ("driveline.yaml", "engine_map.yaml", "cvt_efficiency.yaml")
CONTROLLER_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers", "recorder")


def generate_launch_description():
    share = get_package_share_directory("flywheel_hybrid")
    files = [os.path.join(share, "config", f) for f in PARAM_FILES]
    overrides = {
        "driveline": LaunchConfiguration("driveline"),
        "cycle": LaunchConfiguration("cycle"),
        "lockstep": LaunchConfiguration("lockstep"),
        "plant_wait_for_subscribers": 5,
    }
    args = [
        DeclareLaunchArgument("driveline", default_value="hybrid", description="hybrid or direct"),
        DeclareLaunchArgument("cycle", default_value="ece15", description="shipped cycle name or CSV path"),
        DeclareLaunchArgument("lockstep", default_value="true", description="false = wall-clock 100 Hz"),
        DeclareLaunchArgument("plant", default_value="true", description="start plant_simulator"),
    ]
    nodes = [Node(package="flywheel_hybrid", executable=name, name=name, parameters=files + [overrides],
                  output="screen") for name in CONTROLLER_NODES]
    nodes.append(Node(package="flywheel_hybrid", executable="plant_simulator", name="plant_simulator",
                      parameters=files + [overrides], output="screen",
                      condition=IfCondition(LaunchConfiguration("plant"))))
    return LaunchDescription(args + nodes)
