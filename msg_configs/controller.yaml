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
