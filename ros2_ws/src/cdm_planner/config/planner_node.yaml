# planner_node parameters (cdm_planner/planner_node.py).
planner_node:
  ros__parameters:
    start_delay: 0.2          # [s] t_start of a plan = sim time of the latest /odom + this
    max_velocity: 2.0         # [m/s] largest forward takeoff velocity accepted on /cmd_jump
    library_dir: ""           # "" = the installed share/cdm_planner/library
    warm_up: true             # create both IPOPT solvers at start-up (about 20-30 s; with chain_jumps and chained_plans solve the chained one too, +15 s)
    chain_jumps: false        # a forward command during a jump bounces from its landing (continuous jumping)
    keep_jumping: false       # a command stays in force, jump after jump, until ~/stop (implies chain_jumps)
    chained_plans: solve      # solve: re-solve each chained jump (2-5 s); library: the stored chained entry (real time)
    diagnostics_rate_hz: 10.0 # [Hz]
