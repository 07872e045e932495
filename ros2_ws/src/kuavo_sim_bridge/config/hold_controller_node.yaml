hold_controller_node:
  ros__parameters:
    # Joint-PD gains by joint type (both legs). Ankle kp must exceed m g h / 2 ~ 100 N m/rad.
    kp.hip_yaw: 150.0
    kp.hip_roll: 300.0
    kp.hip_pitch: 300.0
    kp.knee_pitch: 300.0
    kp.ankle_pitch: 200.0
    kd.hip_yaw: 3.0
    kd.hip_roll: 10.0
    kd.hip_pitch: 10.0
    kd.knee_pitch: 10.0
    kd.ankle_pitch: 4.0
