# Quarter-car Skyhook, eq. 8, at the paper's optimum g_f = 1800, g_r = 1400 N s/m (Section 4.2).
/**:
  ros__parameters:
    algorithm: skyhook
    g_f: 1800.0
    g_r: 1400.0
