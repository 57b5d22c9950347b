# The soft passive reference of eq. 24-27: both dampers at 0 A.
#   ros2 run mr_halfcar_ros controller --ros-args --params-file params_passive_0A.yaml
/**:
  ros__parameters:
    algorithm: passive
    passive_current: 0.0
