# case3_26cm on a firmer floor: the soles' contact time constant 0.005 s instead of MuJoCo's
# default 0.02 s (SimConfig.sole_contact_timeconst; standing, the soles sink 0.5 mm instead of
# 1.1 mm). Everything else, the controllers included, is case3_26cm's. Measured in-process, seeds
# 0-7 (docs/closed_loop.md): all three jumps land for 7 of 8 seeds (seed 5 falls in its second),
# 8 of 8 on the default floor; with the unbounded plan (before the bound) 8 of 8 here and 4 of 8
# there. Not the default: on the firm floor the continuous Case 2 falls in its 2.0 m/s jumps.
description: "Case 3 highest on a firmer floor: three 0.26 m in-place jumps, noise on, soles' contact 0.005 s"
jumps: [in_place_0.26, in_place_0.26, in_place_0.26]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
estimator_overrides: {velocity_gate: true}
sim_overrides: {sole_contact_timeconst: 0.005}
