# The run shown in docs/tuning.md: msg_configs/tune_skyhook.yaml on a coarse, short sweep
# (10 frequencies x 2 s) so that it finishes in a minute or two on a busy 2-core machine.
controller: {algorithm: skyhook, ideal_sensing: true}
space:
  g_f: {low: 0.0, high: 8000.0}
  g_r: {low: 0.0, high: 8000.0}
objective: {J_avg: 1.0}
constraints: {stroke_peak: 0.05}
sweep: {freqs: "1.0:10.0:1.0", phases: [in, anti], dwell: 2.0, eval_window: 1.0}
study: {sampler: tpe, seed: 0, trials: 32, batch: 8}
