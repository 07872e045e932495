# wbc_node parameters (momentum_ik/wbc_node.py); wbc.* is momentum_ik.config.WbcConfig.
wbc_node:
  ros__parameters:
    lockstep: true          # wait for the /ik/reference of each state tick
    reference_wait: 1.0     # [s wall] in lockstep, give up waiting after this (then: newest or damping)
    wbc:
      reference_timeout: 0.02  # [s sim] older reference -> joint damping (safe mode)
      damping: 2.0             # [N·m·s/rad] safe mode
      w_torso: 10.0
      w_foot: 10.0
      w_joint: 1.0
      w_force_plan: 10.0       # [1/N²] pull toward the MPC's forces (launch, landing)
      w_torso_plan: 0.1        # the torso and joint tasks' weights then (force-led stance)
      w_joint_plan: 0.1
      w_torso_landing: 10.0    # the torso's weight in the landing's force-led stance
      w_torso_flight: 3.0      # the torso's weight in a forward flight (below the swing feet's 10)
      w_torso_flight_in_place: 10.0  # in flight below in_place_speed
      in_place_speed: 0.25     # [m/s] horizontal CoM speed
      pd_kp:                   # low-gain joint PD around the IK reference, by joint type [N·m/rad]
        hip_yaw: 20.0
        hip_roll: 20.0
        hip_pitch: 20.0
        knee_pitch: 20.0
        ankle_pitch: 10.0
      pd_kd:                   # [N·m·s/rad]
        hip_yaw: 1.0
        hip_roll: 1.0
        hip_pitch: 1.0
        knee_pitch: 1.0
        ankle_pitch: 0.5
