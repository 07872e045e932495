# Case 3 (Fig. 8) nearer the hardware's ≈ 0.28 m: three consecutive in-place jumps of the
# library's in_place_0.24 (0.24 m ballistic CoM apex rise, 0.45 s of flight) with sensor noise
# on, the estimator's velocity gate on (as case3_26cm; gated or not, seeds 0-8 land all 27
# jumps). Measured in-process (docs/closed_loop.md): CoM rise 0.22 m, foot clearance 0.24-0.25 m.
description: "Case 3 higher: three consecutive 0.24 m in-place jumps, sensor noise on, estimator gate on"
jumps: [in_place_0.24, in_place_0.24, in_place_0.24]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
estimator_overrides: {velocity_gate: true}
