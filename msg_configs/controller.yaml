# Controller defaults (Section 3). Every entry is also a ROS parameter of the controller node.
algorithm: skyhook          # passive | skyhook | skyhook2d_heave | skyhook2d_pitch | mixed_fxlms
passive_current: 0.0        # A, the "soft" reference at 0 A
ideal_sensing: false        # true: the controller reads the simulator's states (the paper's setting)

# Quarter-car Skyhook, eq. 8 (the paper's optimum)
g_f: 1800.0                 # N s/m
g_r: 1400.0                 # N s/m

# 2-D Skyhook (clipped LQ), eq. 9-18, Bryson's rule eq. 10.
# Only s_vs (heave variant) or s_ws (pitch variant) is finite; s_F limits both damper forces.
s_vs: 0.25                  # m/s
s_ws: 0.2                   # rad/s
s_F: 1000.0                 # N

# Mixed Skyhook + FxLMS, Section 3.3 and eq. 19
fxlms_taps: 128             # M
fxlms_mu: 0.007             # adaptation step
fxlms_leakage: 0.997        # gamma
fxlms_zeta: 1.0e-15         # regulariser of the normalisation
c_avg: -1.0                 # N s/m, fictitious damper; < 0 means "derive from the tanh model"
c_avg_v_ref: 0.5            # m/s, velocity range of the tanh-model average that defines c_avg

# Velocity estimator (sensor-based path)
estimator_f_hp: 0.1         # Hz, corner of the leaky integrator that turns acceleration into velocity
estimator_f_obs: 20.0       # Hz, bandwidth of the stroke observer (damper piston velocity)

# Safety (mr_halfcar_ros/control/safety.py). A reading that is NaN/inf or beyond these limits is rejected:
# the estimator holds its last good state and the reject is counted on /diagnostics.
max_acceleration: 490.5     # m/s^2 = 50 g; the sweep's largest readings are a few g (a wheel-carrier
                            # accelerometer of a car is specified to ~50 g), so more is a glitch
max_pitch_rate: 35.0        # rad/s (2000 deg/s, a MEMS gyro's largest full scale)
damper_travel: 0.1          # m from the static position; the paper's sweep reaches 27 mm, a car
                            # damper's half travel is ~0.1 m, so a larger stroke cannot be real
sensor_timeout: 0.05        # s (25 control periods, 1/10 of the ~2 Hz body mode period): after this
                            # without sensor data the controller is blind and commands:
max_stamp_jump: 0.5         # s: a sensor stamp this far ahead of its topic's last accepted one
                            # (or behind it) is rejected and counted, and moves nothing; 3 in a row
                            # that agree with each other are a new clock (a restarted plant)
failsafe_current: 0.5       # A: a medium current keeps body and wheels damped (between the 0 A
                            # soft and the 1.33 A hard characteristic) while blind; 0 A would leave
                            # the body mode under-damped, 1.33 A would pass the road to the body
fxlms_weight_limit: 1.0e+5  # N s/m per tap; the paper's sweep stays below ~830, so a tap beyond
                            # this (or not finite) means divergence: the filter is reset
