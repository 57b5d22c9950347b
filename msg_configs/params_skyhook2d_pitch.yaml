# 2-D Skyhook (clipped LQ, eq. 9-18) tuned for pitch: Bryson limit on w_s only (eq. 10).
/**:
  ros__parameters:
    algorithm: skyhook2d_pitch
    s_ws: 0.05
    s_F: 1000.0
