"""ros2 launch mr_halfcar_ros realtime.launch.py [namespace:=/car1] [algorithm:=mixed_fxlms]
[params_file:=...] [record:=true] [bag:=...] [frequencies:='[2.0]'] [dwell:=8.0] [phase:=in]

The realtime graph: plant + controller (+ recorder with record:=true), on the wall clock.
The nodes and their parameters come from mr_halfcar_ros.nodes.launch_spec (docs/ros_graph.md)."""
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from mr_halfcar_ros.nodes.launch_spec import ARGUMENTS, PACKAGE, node_specs

GRAPH = "realtime"


def _nodes(context):
    args = {a.name: LaunchConfiguration(a.name).perform(context) for a in ARGUMENTS}
    return [Node(package=PACKAGE, executable=n.executable, name=n.name, namespace=n.namespace,
                 parameters=n.parameters, output="screen")
            for n in node_specs(GRAPH, args)]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(a.name, default_value=a.default, description=a.description)
         for a in ARGUMENTS] + [OpaqueFunction(function=_nodes)])
