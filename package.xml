<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>srms_modal_ros</name>
  <version>0.1.0</version>
  <description>Exact vibration analysis (transcendental determinant, Wittrick-Williams complete) and a reduced
    flexible-dynamics simulator of the Space Shuttle Remote Manipulator System, as rclpy nodes over a pure
    numpy/scipy core (srms_core).</description>
  <maintainer email="srms@example.invalid">srms developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- launch/srms.launch.py (not needed by the nodes or the tests) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- every module the tests import beyond the exec_depends (test/test_package.py checks it) -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-setuptools</test_depend>
  <!-- the optional extras, so that colcon test runs the same code as make test: the compiled
       simulator (numba), the report figures (matplotlib), the Dask sweep (dask, distributed) -->
  <test_depend>python3-numba</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>python3-dask</test_depend>
  <test_depend>python3-distributed</test_depend>
  <test_depend>python3-sympy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
