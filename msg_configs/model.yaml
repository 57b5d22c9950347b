# Half-car model, MR damper models and timing: the paper's values (Section 2, 4) are the defaults.
# SI units everywhere. Displacements are deviations from static equilibrium (docs/model.md).
vehicle:                # eq. 1-2, "Parameters of the Simulated 4 DOFs Half-Car Model"
  L_f: 1.116            # m, CG to front axle
  L_r: 1.232            # m, CG to rear axle
  m_s: 348.0            # kg, sprung mass
  I_sL: 175.2           # kg m^2, pitch inertia
  k_sf: 28000.0         # N/m
  k_sr: 30400.0         # N/m
  c_sf: 971.0           # N s/m
  c_sr: 2464.0          # N s/m
  m_uf: 23.7            # kg
  m_ur: 64.3            # kg
  k_uf: 169000.0        # N/m, tyre
  k_ur: 169000.0        # N/m, tyre
  c_uf: 883.0           # N s/m, tyre
  c_ur: 883.0           # N s/m, tyre
  alpha_mr_f_deg: 63.0  # deg, damper inclination
  alpha_mr_r_deg: 63.0  # deg
  g: 9.81               # m/s^2, for the accelerometers' specific force

bouc_wen:               # eq. 3-5 (plant side)
  i_max: 1.33           # A
  t_mr: 0.012           # s, first-order force lag F -> F*
  n: 2
  k_bw: 0.001
  x_bw: 1.5
  alpha_poly: [93506.0, 888021.0, 27374.0, -294583.0]   # alpha_{j,bw}, j = 0..3
  c_poly: [792.0, 4195.0, -6390.0, 2565.0]              # c_{j,bw}, j = 0..3
  gamma: 987288.0
  beta: 983237.0
  A: 7.979

tanh:                   # eq. 6-7 (controller side)
  alpha0: -23.05
  alpha1: 1215.0
  beta: 36.47
  gamma: 1.6
  c: 1203.0
  k: 1297.0

timing:
  plant_rate_hz: 1000.0     # T_s,model = 1 ms
  control_rate_hz: 500.0    # T_s,control = 2 ms
  substeps: 4               # fixed RK4 substeps per plant period (convergence: test_plant.py)

road:                   # Section 4; docs/model.md, Road excitation
  amplitude: 0.3        # m/s, velocity amplitude of the (1 - cos) bumps

sensors:                # what the plant's sensors add to the truth (0 = ideal); seeded, per sensor
  seed: 0
  accel_noise_std: 0.0  # m/s^2, every accelerometer (body front/rear, axle front/rear)
  accel_bias: 0.0       # m/s^2
  gyro_noise_std: 0.0   # rad/s
  gyro_bias: 0.0        # rad/s
  stroke_noise_std: 0.0 # m
  stroke_bias: 0.0      # m

# Sensor streams (model/streams.py, docs/streams.md): how each sensor topic's messages reach the
# controller. All 0 = the ideal stream (every plant sample, stamped with its plant time, at once).
#   rate_hz       Hz, output rate (0 = plant rate; at most the plant rate; a rate that does not
#                 divide it takes the nearest plant sample, and the stamp is that sample's time)
#   jitter        s, standard deviation of white Gaussian stamp noise
#   clock_offset  s, constant offset of the sensor's clock (added to every stamp)
#   delay         s, transport delay (whole plant periods)
#   dropout       probability in [0, 1) that a message is lost
#   burst_rate    1/s, expected starts of a dropout burst; burst_length s, its length
#   lsb           quantisation step (the channel's unit: m/s^2 or m); 0 = none
#   drift         bias random walk, the channel's unit per sqrt(s)
#   range         saturation at +-range, the channel's unit; 0 = none
#   gyro_lsb, gyro_drift, gyro_range: the same for the gyro of imu_body_front (rad/s)
#   fail_from, fail_until  s of segment time: fault injection, the sensor dead in between
#                 (0: never / never returns); fail_channel 0: the topic falls silent, 1 or 2:
#                 only that channel (field order of the topic) reads NaN
stream_imu_body_front: {rate_hz: 0.0, jitter: 0.0, clock_offset: 0.0, delay: 0.0, dropout: 0.0,
  burst_rate: 0.0, burst_length: 0.0, lsb: 0.0, drift: 0.0, range: 0.0, gyro_lsb: 0.0,
  gyro_drift: 0.0, gyro_range: 0.0, fail_from: 0.0, fail_until: 0.0, fail_channel: 0}
stream_imu_body_rear: {rate_hz: 0.0, jitter: 0.0, clock_offset: 0.0, delay: 0.0, dropout: 0.0,
  burst_rate: 0.0, burst_length: 0.0, lsb: 0.0, drift: 0.0, range: 0.0, gyro_lsb: 0.0,
  gyro_drift: 0.0, gyro_range: 0.0, fail_from: 0.0, fail_until: 0.0, fail_channel: 0}
stream_accel_axle_front: {rate_hz: 0.0, jitter: 0.0, clock_offset: 0.0, delay: 0.0, dropout: 0.0,
  burst_rate: 0.0, burst_length: 0.0, lsb: 0.0, drift: 0.0, range: 0.0, gyro_lsb: 0.0,
  gyro_drift: 0.0, gyro_range: 0.0, fail_from: 0.0, fail_until: 0.0, fail_channel: 0}
stream_accel_axle_rear: {rate_hz: 0.0, jitter: 0.0, clock_offset: 0.0, delay: 0.0, dropout: 0.0,
  burst_rate: 0.0, burst_length: 0.0, lsb: 0.0, drift: 0.0, range: 0.0, gyro_lsb: 0.0,
  gyro_drift: 0.0, gyro_range: 0.0, fail_from: 0.0, fail_until: 0.0, fail_channel: 0}
stream_damper_stroke: {rate_hz: 0.0, jitter: 0.0, clock_offset: 0.0, delay: 0.0, dropout: 0.0,
  burst_rate: 0.0, burst_length: 0.0, lsb: 0.0, drift: 0.0, range: 0.0, gyro_lsb: 0.0,
  gyro_drift: 0.0, gyro_range: 0.0, fail_from: 0.0, fail_until: 0.0, fail_channel: 0}
