sim_node:
  ros__parameters:
    mode: lockstep               # lockstep | realtime
    command_timeout: 0.5         # [s] wall time to wait for a tick's command before the fallback
    disturbance_duration: 0.1    # [s] duration of each /disturbance wrench (paper Case 1: 0.1 s)
    start_paused: false          # wait for ~/pause false (the graph runner uses this)
    duration: 0.0                # [s] sim time after which the node stops itself (0: run forever)
    summary_path: ""             # JSON summary written at exit (counts, RTF, fall)
    diagnostics_rate: 10.0       # [Hz] of sim time
    physics_rate_hz: 1000.0      # 1000 or 2000
    control_rate_hz: 500.0       # divides physics_rate_hz
    seed: 0
    noise.enabled: true
    noise.joint_position: 0.0002 # [rad]
    noise.joint_velocity: 0.02   # [rad/s]
    noise.imu_orientation: 0.002 # [rad]
    noise.gyro: 0.005            # [rad/s]
    noise.accelerometer: 0.05    # [m/s^2]
    fallback: damping            # damping | zero
    fallback_damping: 5.0        # [N m s/rad]
    fall_tilt_deg: 60.0
    fall_base_height: 0.3        # [m]
    max_disturbance_force: 500.0   # [N]
    max_disturbance_torque: 200.0  # [N m]
    max_disturbance_duration: 2.0  # [s]
    contact_force_threshold: 20.0  # [N]
    forward_before_sensing: true  # IMU and contacts at the encoders' state, not 1 physics step before (SimConfig)
    sole_contact_timeconst: 0.02  # [s] MuJoCo solref time constant of the soles' ground contact (softness)
    sole_friction_timeconst: 0.0  # [s] the same contacts' friction (solreffriction; 0: the normal one's); 0.002: no creep
