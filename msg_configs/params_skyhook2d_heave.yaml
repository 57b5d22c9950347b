# 2-D Skyhook (clipped LQ, eq. 9-18) tuned for heave: Bryson limit on v_s only (eq. 10).
/**:
  ros__parameters:
    algorithm: skyhook2d_heave
    s_vs: 0.05
    s_F: 1000.0
