# Paper Sec. IV, Case 3 (Fig. 8): three consecutive in-place jumps with sensor noise on.
description: "Case 3: three consecutive in-place jumps, sensor noise on"
jumps: [in_place, in_place, in_place]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
