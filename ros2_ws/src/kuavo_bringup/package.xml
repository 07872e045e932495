<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kuavo_bringup</name>
  <version>0.1.0</version>
  <description>Command line, demo, graph runner and review tools of the kuavo-cdm-mpc workspace.</description>
  <maintainer email="maintainers@kuavo-cdm-mpc.dev">kuavo-cdm-mpc maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>kuavo_description</exec_depend>
  <exec_depend>kuavo_sim_bridge</exec_depend>
  <exec_depend>cdm_planner</exec_depend>
  <exec_depend>cdm_mpc</exec_depend>
  <exec_depend>momentum_ik</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <!-- Python dependencies (numpy, scipy, pin, mujoco, casadi, osqp, ...) are pinned
       once for the workspace in requirements.lock at the repository root. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
