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

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (pure-Python bag reader/writer) has no rosdep key: it is pip-only.
       Install it with `pip install rosbags==0.11.9` (pinned in requirements.txt). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
