"""An example package outside mr_halfcar_ros: one control law, registered by entry point."""
