# ik_node parameters (momentum_ik/ik_node.py); cmik.* and landing.* are momentum_ik.config.
ik_node:
  ros__parameters:
    form: simplified       # simplified (Eq. 19, the real-time form) or instantaneous (Eq. 18)
    control_period: 0.002  # [s] nominal tick (the stamps' spacing is used when they are regular)
    mpc_period: 0.01       # [s] the MPC's tick (Table II: 10 ms)
    plan_delay: 0.01       # [s] tick t uses the plan of the last MPC tick <= t - plan_delay (lockstep)
    plan_wait: 1.0         # [s wall] wait that long for the wanted plan, then use the newest
    plan_timeout: 0.05     # [s sim] a plan older than this (beyond plan_delay) is stale: hold
    follow_measured_phases: [landing]  # supervised: the IK's q relaxes toward the measured one in these phases
    cmik:
      k_rho: 10.0          # Table II
      k_r: 10.0            # Table II
      k_R: 1.0             # Table II
      k_R_flight: 1.0      # the same in flight, where the angular momentum is conserved
      k_R_landing: 3.0     # the same in the landing phase (Table II: 1; see CmikConfig)
      follow_time_constant: 0.1  # [s] its time constant
      stance_feet: planned # stance points in the plan's last stance interval: planned (interpolated) or held (at the knot)
      torso_nominal: level # Eq. (21)'s R* in stance: level, or planned (the planner's torso, where /mpc/plan carries it)
    landing:
      kp_xi: 0.1           # Table II
      kd_xi: 0.03
      kp_theta: 0.5
      kd_theta: 0.2
      leg_vector: touchdown  # xi^mpc: the MPC's leg vector at the planned touchdown (or: current)
      foot_rate: planned     # the rho-dot in xi-dot^est: the MPC's (or: measured)
      retraction_time: 0.0   # [s] swing feet's ground-speed matching before touchdown (0: off, Eq. 22 alone)
