"""ROS 2 launch file (for a full ROS install) starting the same graph as `flywheel-hybrid launch`.

    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py driveline:=hybrid cycle:=ece15
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py lockstep:=false          # real time
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py namespace:=/car2         # a second vehicle
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py plant:=bus               # the plant behind a CAN bus:
        # vehicle_bus_bridge + the bus-side vehicle (flywheel-hybrid-ecu) on a host-local bus
    ros2 launch flywheel_hybrid flywheel_hybrid.launch.py plant:=none              # no plant: the bridge to a
        # real car is started on its own (bus_interface: socketcan, bus_channel: can0)

Every node reads the same parameter files as the batch runner (config/*.yaml).  The plant
exits at the end of the cycle (0 = done, 3 = failed) after writing its results to
``results_file``; its exit shuts the launch down, and the other nodes end cleanly (the
recorder closes its file).  Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in the environment
that runs it.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, ExecuteProcess, LogInfo, RegisterEventHandler
from launch.conditions import LaunchConfigurationEquals
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from flywheel_hybrid.bus.transport import run_channel
from flywheel_hybrid.params import load_params

PARAM_FILES = ("driveline.yaml",)          # the maps are data files it names (engine_map_file, ...)
CONTROLLER_NODES = ("driver", "pedal_translation", "steering_management", "component_controllers", "recorder")
PLANT_NODE = {"sim": "plant_simulator", "bus": "vehicle_bus_bridge"}
BUS_RUN_ID = 99                             # plant:=bus: the host-local bus of run 99 (port 46099)


def generate_launch_description():
    share = get_package_share_directory("flywheel_hybrid")
    files = [os.path.join(share, "config", f) for f in PARAM_FILES]
    bus_channel = run_channel(load_params(files).bus_interface, BUS_RUN_ID)
    overrides = {
        "driveline": LaunchConfiguration("driveline"),
        "cycle": LaunchConfiguration("cycle"),
        "lockstep": LaunchConfiguration("lockstep"),
        "record_dir": LaunchConfiguration("record_dir"),
        "results_file": LaunchConfiguration("results_file"),
    }
    args = [
        DeclareLaunchArgument("driveline", default_value="hybrid", description="hybrid or direct"),
        DeclareLaunchArgument("cycle", default_value="ece15", description="shipped cycle name or CSV path"),
        DeclareLaunchArgument("lockstep", default_value="true", description="false = wall-clock 100 Hz"),
        DeclareLaunchArgument("plant", default_value="sim",
                              description="sim: plant_simulator; bus: bridge + bus-side vehicle; none: no plant"),
        DeclareLaunchArgument("namespace", default_value="", description="ROS namespace of the graph"),
        DeclareLaunchArgument("record_dir", default_value="recordings", description="recorder output folder"),
        DeclareLaunchArgument("results_file", default_value="plant_results.json",
                              description="where the plant writes its results document"),
    ]
    ns = LaunchConfiguration("namespace")
    actions = []
    for choice, plant_name in PLANT_NODE.items():
        when = LaunchConfigurationEquals("plant", choice)
        graph = dict(overrides, graph_nodes=",".join(CONTROLLER_NODES + (plant_name,)))
        if choice == "bus":
            graph["bus_channel"] = bus_channel
        actions += [Node(package="flywheel_hybrid", executable=name, name=name, namespace=ns,
                         parameters=files + [graph], output="screen", condition=when) for name in CONTROLLER_NODES]
        plant = Node(package="flywheel_hybrid", executable=plant_name, name=plant_name, namespace=ns,
                     parameters=files + [graph], output="screen", condition=when)
        actions.append(plant)
        if choice == "bus":
            ecu = ["flywheel-hybrid-ecu", "--serve-bus"] + sum((["--params-file", f] for f in files), [])
            ecu += ["-p", ["driveline:=", LaunchConfiguration("driveline")],
                    "-p", ["cycle:=", LaunchConfiguration("cycle")],
                    "-p", ["lockstep:=", LaunchConfiguration("lockstep")]]
            actions.append(ExecuteProcess(cmd=ecu + ["-p", f"bus_channel:={bus_channel}"], name="vehicle_ecu_sim",
                                          output="screen", condition=when))
        actions.append(RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[
            LogInfo(msg=f"{plant_name} finished the cycle (results in results_file): shutting the graph down"),
            EmitEvent(event=Shutdown(reason="the cycle is over"))])))
    none = LaunchConfigurationEquals("plant", "none")
    none_graph = dict(overrides, graph_nodes=",".join(CONTROLLER_NODES + ("vehicle_bus_bridge",)))
    actions += [Node(package="flywheel_hybrid", executable=name, name=name, namespace=ns,
                     parameters=files + [none_graph], output="screen", condition=none) for name in CONTROLLER_NODES]
    return LaunchDescription(args + actions)
