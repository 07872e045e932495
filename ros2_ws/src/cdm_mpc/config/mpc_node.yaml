# mpc_node parameters (cdm_mpc/mpc_node.py).
mpc_node:
  ros__parameters:
    inertia_model: cdm     # cdm (non-constant inertia, Eq. 12) or srbm (constant, the baseline)
    period: 0.01           # [s] MPC rate; must equal the knot spacing (Table II: 10 ms)
    max_iterations: 1      # SQP iterations per tick from the shifted previous solution
    cold_iterations: 10    # SQP iterations when there is no previous solution for this plan
    deadline: 0.0          # [s wall] a warm solve slower than this is late: publish the previous plan shifted (0: off, lockstep)
    mpc:                   # MpcConfig (cdm_mpc/problem.py), Eq. (17): its defaults, restated
      knots: 100           # N (Table II: 1 s horizon)
      dt: 0.01             # [s] knot spacing (Table II); equals period
      f_max: 2000.0        # [N] per contact point (Table II)
      xi_min: 0.4          # [m] (Table II)
      swing_step: 0.03     # [m] per knot and axis: 3 m/s (case2_continuous_25ms: 0.05)
      friction: 0.8        # μ of the pyramids
      w_force: 1.0e-6
      w_acc: 1.0e-4
      w_hdot: 1.0e-4
      w_beta: 1.0e-6
      w_step: 1.0
      w_com: 100.0
      w_com_velocity: 1.0
      w_momentum: 1.0
      w_contact: 100.0
      w_orientation: 10.0
      w_ground: 1.0e+5
      w_xi: 1.0e+5
