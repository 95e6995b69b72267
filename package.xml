<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sr4c_contour</name>
  <version>0.1.0</version>
  <description>
    Contouring control of the SR4C 6-axis arm along NURBS paths: a local (Frenet) task-frame
    cross-coupled controller, a Pinocchio-simulated robot, trajectory and error-logging nodes,
    and bag analysis that reproduces Wang et al., Symmetry 2022, Tables 3 and 4.
  </description>
  <maintainer email="sr4c-contour@example.com">sr4c_contour maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- URDFs of real arms for robot.urdf_file (ros-jazzy-example-robot-data) -->
  <exec_depend>example-robot-data</exec_depend>
  <!-- dask and distributed (experiment sweep) have no rosdep key: requirements-ros.txt -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
