<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mr_halfcar_ros</name>
  <version>0.1.0</version>
  <description>
    Semi-active MR-damper half-car suspension: ROS 2 plant, controller and recorder nodes,
    parameter sweeps, bag recording and analysis.
  </description>
  <maintainer email="dev@mr-halfcar.local">mr_halfcar_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every module the package imports, by its rosdep key (test/test_package_xml.py checks
       the imports against this list). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- the launch files in launch/ -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-sqlalchemy</exec_depend>
  <!-- No rosdep key: rosbags (pure-Python bag reader/writer), mcap (MCAP reader of
       mr-halfcar-analyze), optuna (mr-halfcar-tune) and dask / distributed (mr-halfcar-montecarlo)
       are pip-only. Install them with `pip install rosbags==0.11.9 mcap==1.6.0 optuna==5.1.0
       dask==2026.8.0 distributed==2026.8.0` (pinned, with their own pins, in requirements.txt).
       Optional: pyarrow, for mr-halfcar-montecarlo's Parquet output. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
