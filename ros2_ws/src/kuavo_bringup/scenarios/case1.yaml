# Paper Sec. IV, Case 1 (Fig. 5): in-place jump, 20 N·m pitch torque on the torso for 0.1 s
# at the apex (1.344 s: the undisturbed jump's CoM apex). ./kuavo demo --scenarios case1 also
# runs it with SRBM-MPC, the baseline (inertia_model: srbm), and compares the two as Fig. 5
# does (case1-compare/); ./kuavo case1-sweep is the Monte Carlo version.
description: "Case 1: in-place jump, 20 N·m pitch torque on the torso for 0.1 s at the apex"
jumps: [in_place]
first_jump_at: 0.5
rest: 1.0  # standing time after the plan: as the Monte Carlo sweep's SETTLE, to see it stand still
inertia_model: cdm
noise: false
seed: 0
disturbances:
  - {start_time: 1.344, duration: 0.1, torque_W: [0.0, 20.0, 0.0]}
