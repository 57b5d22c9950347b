"""ros2 launch mr_halfcar_ros lockstep.launch.py [namespace:=/car1] [algorithm:=mixed_fxlms]
[params_file:=...] [record:=true] [bag:=...] [frequencies:='[2.0]'] [dwell:=8.0] [phase:=in]

The lockstep graph: plant + controller (+ recorder with record:=true), all on the plant's
/clock (use_sim_time).
The nodes and their parameters come from mr_halfcar_ros.nodes.launch_spec (docs/ros_graph.md)."""
from mr_halfcar_ros.nodes.launch_spec import launch_description

GRAPH = "lockstep"


def generate_launch_description():
    return launch_description(GRAPH)
