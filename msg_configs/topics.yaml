# The topic contract: every topic of the graph, read by the nodes, the recorder and the analysis.
# Units SI, frames per REP-103 (x forward, y left, z up; pitch positive nose-down = about +y).
# Every message's header.stamp is the time of the plant sample it belongs to.
# JointState topics marked `vector: true` are stamped named vectors: name[j] labels position[j]
# (velocity and effort are empty); their `names` list below is the exact order.
# An Imu field that carries a signal of mr_halfcar_ros.signals.SensorReadings says which:
# {signal: <field name of SensorReadings>, doc: <description>} (nodes/codec.py maps by it).
qos_profiles:
  sensor_data: {reliability: best_effort, history: keep_last, depth: 5}     # rclpy qos_profile_sensor_data
  reliable: {reliability: reliable, history: keep_last, depth: 100}
  latched: {reliability: reliable, history: keep_last, depth: 1, durability: transient_local}
  clock: {reliability: best_effort, history: keep_last, depth: 1}

topics:
  imu_body_front:
    name: /halfcar/sensors/imu_body_front
    type: sensor_msgs/msg/Imu
    qos: sensor_data
    rate_hz: 1000.0
    publisher: plant
    frame_id: body_front
    fields:
      linear_acceleration.z: {signal: acc_body_f, doc: "specific force at the body above the front axle, m/s^2, +g at rest"}
      angular_velocity.y: {signal: gyro_pitch, doc: "body pitch rate omega_s, rad/s, positive nose-down"}
      other: "orientation_covariance[0] = -1 (no orientation); x, y components 0"
  imu_body_rear:
    name: /halfcar/sensors/imu_body_rear
    type: sensor_msgs/msg/Imu
    qos: sensor_data
    rate_hz: 1000.0
    publisher: plant
    frame_id: body_rear
    fields:
      linear_acceleration.z: {signal: acc_body_r, doc: "specific force at the body above the rear axle, m/s^2"}
      other: "orientation_covariance[0] = -1, angular_velocity_covariance[0] = -1 (accelerometer only)"
  accel_axle_front:
    name: /halfcar/sensors/accel_axle_front
    type: sensor_msgs/msg/Imu
    qos: sensor_data
    rate_hz: 1000.0
    publisher: plant
    frame_id: axle_front
    fields:
      linear_acceleration.z: {signal: acc_axle_f, doc: "specific force at the front wheel carrier, m/s^2"}
      other: "orientation_covariance[0] = -1, angular_velocity_covariance[0] = -1"
  accel_axle_rear:
    name: /halfcar/sensors/accel_axle_rear
    type: sensor_msgs/msg/Imu
    qos: sensor_data
    rate_hz: 1000.0
    publisher: plant
    frame_id: axle_rear
    fields:
      linear_acceleration.z: {signal: acc_axle_r, doc: "specific force at the rear wheel carrier, m/s^2"}
      other: "orientation_covariance[0] = -1, angular_velocity_covariance[0] = -1"
  damper_stroke:
    name: /halfcar/sensors/damper_stroke
    type: sensor_msgs/msg/JointState
    qos: sensor_data
    rate_hz: 1000.0
    publisher: plant
    vector: true
    names: [stroke_f, stroke_r]   # = mr_halfcar_ros.signals.SensorReadings stroke_f, stroke_r
    fields:
      position: "z_mr: piston stroke along the damper axis from equilibrium, m, + = extension;
        front (stroke_f) and rear (stroke_r) MR damper"
  sensor_sync:
    name: /halfcar/sensor_sync
    type: sensor_msgs/msg/JointState
    qos: reliable
    rate_hz: 1000.0         # lockstep plant only (docs/streams.md)
    publisher: plant
    vector: true
    names: [imu_body_front, imu_body_rear, accel_axle_front, accel_axle_rear, damper_stroke]
    fields:
      position: "messages published on each sensor topic for the plant sample at header.stamp,
        just before this one (the lockstep controller ticks at that stamp once it has them all:
        deterministic whatever the streams' rates, delays and losses)"
  current_cmd:
    name: /halfcar/damper_current_cmd
    type: sensor_msgs/msg/JointState
    qos: reliable
    rate_hz: 500.0
    publisher: controller
    vector: true
    names: [i_f, i_r]
    fields:
      position: "MR damper coil current command, A, in [0, 1.33]; stamp = the sensor sample it was computed from"
  truth:
    name: /halfcar/ground_truth
    type: sensor_msgs/msg/JointState
    qos: reliable
    rate_hz: 1000.0
    publisher: plant
    vector: true
    # = mr_halfcar_ros.signals.GroundTruth field order (nodes.codec.check_contract refuses others)
    names: [z_s, phi_s, v_s, w_s, a_s, eps_s, v_sf, v_sr, v_uf, v_ur, z_mr_f, z_mr_r, v_mr_f, v_mr_r,
            z_rf, v_rf, a_rf, z_rr, v_rr, a_rr, i_f, i_r, F_f, F_r]
    fields:
      position: "simulator truth: body heave z_s m, pitch phi_s rad, v_s m/s, w_s rad/s, a_s m/s^2,
        eps_s rad/s^2, body-point and wheel velocities m/s, damper strokes/velocities (axial), road
        z/v/a front (rf) and rear (rr), applied currents A, lagged axial damper forces F* N"
  segment:
    name: /halfcar/excitation_segment
    type: sensor_msgs/msg/JointState
    qos: latched
    rate_hz: 0.0            # on each segment start
    publisher: plant
    vector: true
    # the road fields: mr_halfcar_ros.model.roadcode (an older bag has the first six only)
    names: [index, frequency_hz, antiphase, amplitude, dwell_s, eval_s, road, road_class,
            speed_m_s, road_seed, length_m]
    fields:
      position: "segment that starts at header.stamp: index (0, 1, ...), bump frequency Hz,
        antiphase 1 / in phase 0, velocity amplitude m/s (all three 0 on a road), dwell s,
        evaluation window s, road (0 bumps, 1 iso8608, 2 bump, 3 pothole, 4 profile), ISO 8608
        class (A = 0 .. H = 7, -1 none), speed m/s, road seed, road length driven m"
  segment_ack:
    name: /halfcar/segment_ack
    type: sensor_msgs/msg/JointState
    qos: latched
    rate_hz: 0.0            # once per segment announcement
    publisher: controller
    vector: true
    names: [index]
    fields:
      position: "the controller has seen the announcement of segment `index` that starts at
        header.stamp and will reset before that segment's first sample (lockstep handshake: the
        plant publishes no sample of a segment before this arrives or command_timeout passes)"
  recorder_progress:
    name: /halfcar/recorder_progress
    type: sensor_msgs/msg/JointState
    qos: reliable
    rate_hz: 0.0            # every 100 per-sample messages taken (~20 per second of plant time)
    publisher: recorder
    vector: true
    names: [messages]
    fields:
      position: "the recorder has taken every message of the plant's per-sample topics that it
        records (sensor_sync, ground truth) up to the sample at header.stamp, and written
        `messages` messages in all; header.frame_id: the recorder's fully qualified node name;
        a lockstep plant paces itself on the slowest recorder (recorder_lead); not recorded"
  run_params:
    name: /halfcar/run_params
    type: std_msgs/msg/String
    qos: latched
    rate_hz: 0.0            # at start-up and after every accepted parameter change
    publisher: "plant, controller"
    fields:
      data: "YAML of all the publishing node's parameters, in --params-file form
        ({node_fqn: {ros__parameters: {...}}}); no header (the recorder stamps it with the latest
        header stamp it has written, i.e. it applies to the samples that follow)"
  clock:
    name: /clock
    type: rosgraph_msgs/msg/Clock
    qos: clock
    rate_hz: 1000.0
    publisher: plant
    fields:
      clock: "simulation time (lockstep mode only)"
  diagnostics:
    name: /diagnostics
    type: diagnostic_msgs/msg/DiagnosticArray
    qos: reliable
    rate_hz: 1.0
    publisher: "plant, controller"
    fields:
      status: "one DiagnosticStatus per node: rates, period jitter, latency, missed periods, clipped commands"
