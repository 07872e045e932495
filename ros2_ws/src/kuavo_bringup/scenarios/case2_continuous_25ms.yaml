# Case 2 jumped continuously with its 2.0 m/s jumps planned on 25 ms knots
# (cdm_planner.jumps.CHAINED_25MS, outside the library: solve them into a library of your own
# with `./kuavo plan-library --out DIR --extras chained_25ms --only chained_2.0_25ms
# chained_2.0_after_2.0_25ms chained_1.5_after_2.0_25ms` on a copy of the library, then
# `./kuavo run case2_continuous_25ms --library DIR`), and the IK's torso following the plan's
# as in case2_continuous_planned_torso.yaml, and the MPC's swing feet allowed 5 m/s
# (swing_step 0.05 m per 10 ms knot; its default 3 m/s holds the feet back in the 25 ms plans'
# faster swing, and they then touch down 4 cm ahead of the CoM where the plan has 23 cm).
# The 25 ms plans keep the joints 0.1 rad inside their range and are seeded with forward_1.5.
# Seeds 0-7: all twelve jumps without a fall and standing still for 8 of 8, every jump but the
# first 2.0 m/s one landing for 8 of 8; that one peaks at 30.0-37.3 deg (it touches down 8 deg
# forward) and lands for 1 of 8 (docs/closed_loop.md). Not the default.
description: "Case 2, continuous, the 2.0 m/s jumps on 25 ms knots: twelve chained forward jumps, 0.5 -> 2.0 m/s and down"
jumps: [forward_0.5, chained_0.5, chained_0.5, chained_1.0, chained_1.0, chained_1.0,
        chained_1.5, chained_1.5, chained_2.0_25ms, chained_2.0_after_2.0_25ms,
        chained_1.5_after_2.0_25ms, chained_1.0]
first_jump_at: 0.5
rest: 0.0
inertia_model: cdm
noise: true
seed: 0
cmik_overrides: {torso_nominal: planned, k_R: 3.0, stance_feet: held}
mpc_overrides: {swing_step: 0.05}
