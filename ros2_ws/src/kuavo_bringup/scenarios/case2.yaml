# Paper Sec. IV, Case 2 (Fig. 7): continuous forward jumping while the commanded velocity
# steps 0.5 -> 1.0 -> 1.5 -> 2.0 m/s; each jump is the library entry of the command in force.
description: "Case 2: ten consecutive forward jumps, command 0.5 -> 1.0 -> 1.5 -> 2.0 m/s"
jumps: [forward_0.5, forward_0.5, forward_0.5, forward_1.0, forward_1.0, forward_1.0,
        forward_1.5, forward_1.5, forward_2.0, forward_2.0]
first_jump_at: 0.5
rest: 0.0
inertia_model: cdm
noise: true
seed: 0
