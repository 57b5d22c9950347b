"""ros2 launch mr_halfcar_ros lockstep.launch.py [namespace:=/car1] [algorithm:=mixed_fxlms]
[params_file:=...] [record:=true] [bag:=...] [frequencies:='[2.0]'] [dwell:=8.0] [phase:=in]
[autostart:=true] [exit_with_plant:=true]

The lockstep graph: plant + controller (+ recorder with record:=true), all on the plant's
/clock (use_sim_time).
The controller is a managed (lifecycle) node; autostart:=false leaves it unconfigured for
`ros2 lifecycle set /controller configure` / `activate`.
The nodes and their parameters come from mr_halfcar_ros.nodes.launch_spec (docs/ros_graph.md)."""
from mr_halfcar_ros.nodes.launch_spec import launch_description

GRAPH = "lockstep"


def generate_launch_description():
    return launch_description(GRAPH)
