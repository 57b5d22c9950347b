# Mixed Skyhook/FxLMS (Section 3.3): front quarter-car Skyhook, rear FxLMS (eq. 19) on v_uf.
/**:
  ros__parameters:
    algorithm: mixed_fxlms
    g_f: 1800.0
    fxlms_taps: 128
    fxlms_mu: 0.007
    fxlms_leakage: 0.997
    fxlms_zeta: 1.0e-15
    c_avg: -1.0           # < 0: derived from the tanh model (see docs)
    c_avg_v_ref: 0.5
