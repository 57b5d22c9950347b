# mr-halfcar-tune's default tuning file: the quarter-car Skyhook gains g_f, g_r (eq. 8) on the
# reproduction's objective J_avg = (J_vs in phase + J_ws antiphase) / 2, over the paper's sweep
# (Section 4), with ideal sensing (the paper's setting). Names: docs/tuning.md.
controller:                 # fixed for every trial (msg_configs/controller.yaml names)
  algorithm: skyhook
  ideal_sensing: true
space:                      # tuned: name: {low, high, log}, inside the parameter's allowed range
  g_f: {low: 0.0, high: 8000.0}
  g_r: {low: 0.0, high: 8000.0}
objective:                  # minimise the sum of weight x metric
  J_avg: 1.0
constraints:                # metric <= limit; the paper's sweep reaches 27 mm of damper stroke
  stroke_peak: 0.05         # m
sweep:
  freqs: "1.0:10.0:0.1"     # Hz, START:STOP:STEP or a list
  phases: [in, anti]
  dwell: 8.0                # s from rest per scenario
  eval_window: 4.0          # s at the end of the dwell that J is evaluated over
study:
  sampler: tpe              # tpe | cmaes | random
  seed: 0
  trials: 48                # finished trials the study should hold
  batch: 8                  # trials per batch-engine run
