# mr-halfcar-tune: the best trial (#26, objective 0.947281) of study 'tune_quick'.
# mr-halfcar-controller --ros-args --params-file best_params.yaml
/**:
  ros__parameters:
    algorithm: skyhook
    ideal_sensing: true
    g_f: 2731.106533254238
    g_r: 1110.2780467307348
