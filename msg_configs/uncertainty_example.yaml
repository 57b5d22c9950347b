# An uncertainty file for mr-halfcar-montecarlo (docs/montecarlo.md).
# Each uncertain parameter is section.field of msg_configs/model.yaml; its whole support must lie
# in the field's allowed range (a normal one reaches mean +- 6 std: use truncnorm near a bound).
samples: 64               # N vehicles (power of 2 for Sobol's balance)
seed: 12                  # scrambling seed of the quasi-random draws
method: sobol             # sobol | lhs (Latin hypercube)
controllers: [skyhook, skyhook2d_heave, skyhook2d_pitch]   # J against each vehicle's passive 0 A
phases: [in, anti]
excitation:
  freqs: 1.0:10.0:0.5     # Hz, inclusive grid (J integrates 1-10 Hz)
  dwell: 4.0              # s simulated per point, from rest
  eval_window: 2.0        # s, the last part of the dwell that is evaluated
parameters:
  vehicle.m_s: {dist: truncnorm, mean: 348.0, std: 30.0, low: 290.0, high: 420.0}  # kg, payload
  vehicle.I_sL: {dist: uniform, low: 150.0, high: 200.0}                           # kg m^2
  vehicle.k_sf: {dist: normal, mean: 28000.0, std: 1400.0}                         # N/m, +-5 %
  vehicle.k_sr: {dist: normal, mean: 30400.0, std: 1520.0}
  vehicle.c_sf: {dist: uniform, low: 870.0, high: 1070.0}                          # N s/m
  vehicle.c_sr: {dist: uniform, low: 2220.0, high: 2710.0}
  vehicle.k_uf: {dist: uniform, low: 150000.0, high: 190000.0}                     # tyre pressure
  vehicle.k_ur: {dist: uniform, low: 150000.0, high: 190000.0}
  bouc_wen.alpha_poly: {dist: truncnorm, mean: 1.0, std: 0.05, low: 0.85, high: 1.15}  # scale
  bouc_wen.c_poly: {dist: truncnorm, mean: 1.0, std: 0.05, low: 0.85, high: 1.15}      # scale
  bouc_wen.t_mr: {dist: uniform, low: 0.008, high: 0.020}                          # s, MR lag
  road.amplitude: {dist: uniform, low: 0.2, high: 0.4}                             # m/s, bumps
  sensors.accel_noise_std: {dist: uniform, low: 0.0, high: 0.05}                   # m/s^2
  sensors.accel_bias: {dist: normal, mean: 0.0, std: 0.02}                         # m/s^2
