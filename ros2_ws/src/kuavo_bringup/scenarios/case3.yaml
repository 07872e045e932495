# Paper Sec. IV, Case 3 (Fig. 8): three consecutive in-place jumps of ≈ 0.28 m with sensor
# noise on. in_place_0.2: a 0.20 m ballistic CoM apex rise, 0.4 s of flight (the library's
# in_place, Case 1's jump and the in-place /cmd_jump, rises 0.10 m).
description: "Case 3: three consecutive 0.2 m in-place jumps, sensor noise on"
jumps: [in_place_0.2, in_place_0.2, in_place_0.2]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
