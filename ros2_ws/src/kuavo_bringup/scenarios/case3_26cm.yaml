# Case 3 (Fig. 8) at the highest in-place entry of the library: three consecutive jumps of
# in_place_0.26 (0.26 m ballistic CoM apex rise, 0.45 s of flight, its angular momentum bounded
# at 0.5 N·m·s) with sensor noise on. Seeds 0-7: all three land for 8 of 8 (with the unbounded
# plan for 4 of 8; docs/closed_loop.md); 0.28 m has no plan that rises higher in closed loop
# (cdm_planner/jumps.py). The estimator's velocity gate is on here: ungated, each landing lifts
# the height estimate ≈ 3 cm, and the later landings straighten the legs until one falls
# (the unbounded plan, seeds 0-7: all three landed for 1 of 8 ungated, for 4 of 8 gated).
description: "Case 3 highest: three consecutive 0.26 m in-place jumps, sensor noise on, estimator gate on"
jumps: [in_place_0.26, in_place_0.26, in_place_0.26]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
estimator_overrides: {velocity_gate: true}
