"""The ROS 2 side of mr_halfcar_ros: the plant, controller and recorder nodes (thin wrappers
around model/, control/ and accel/) and the one-process graph `mr-halfcar-run` (graph.py).

What the nodes share, one concern per module:
- endpoints: message class, QoS and publisher / subscription of a contract topic key;
- codec: message <-> signal codecs (the one place that maps message fields to signals), stamps;
- diagnostics: period and latency statistics, DiagnosticArray;
- parameters, declarations: the declaration table of each node and its use;
- scheduler, program: when the plant publishes, advances and waits (lockstep, real time), and
  its excitation program; no rclpy;
- process: signal handling, discovery isolation, a node executable's main loop;
- run_plan: the command line and the plan of `mr-halfcar-run` (graph.py runs the nodes);
- controller_params / _segments / _faults / _status, plant_params / _segments / _status:
  functions of one node (its parameters, segments, faults, diagnostics), so that
  controller_node.py and plant_node.py stay about their control and sample paths.
"""
