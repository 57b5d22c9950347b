"""The ROS 2 nodes of mr_halfcar_ros: plant, controller, recorder (thin wrappers around the core).

`common` holds the rclpy-side helpers: QoS and message classes from the topic contract, the
message <-> signal codecs (the one place that maps message fields to signals), stamps and
diagnostics.
"""
