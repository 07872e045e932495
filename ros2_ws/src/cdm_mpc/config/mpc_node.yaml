# mpc_node parameters (cdm_mpc/mpc_node.py).
mpc_node:
  ros__parameters:
    inertia_model: cdm     # cdm (non-constant inertia, Eq. 12) or srbm (constant, the baseline)
    period: 0.01           # [s] MPC rate; must equal the knot spacing (Table II: 10 ms)
    max_iterations: 1      # SQP iterations per tick from the shifted previous solution
    cold_iterations: 10    # SQP iterations when there is no previous solution for this plan
    deadline: 0.0          # [s wall] a warm solve slower than this is late: publish the previous plan shifted (0: off, lockstep)
