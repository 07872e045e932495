<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cdm_planner</name>
  <version>0.1.0</version>
  <description>Kinodynamic motion planner (paper Eq. 4-7) and the jump trajectory library.</description>
  <maintainer email="maintainers@kuavo-cdm-mpc.dev">kuavo-cdm-mpc maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>kuavo_description</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <!-- Python dependencies (numpy, scipy, pin, mujoco, casadi, osqp, ...) are pinned
       once for the workspace in requirements.lock at the repository root. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
