# Case 2 jumped continuously (case2_continuous.yaml) with the IK's Eq. (21) R* taken from the
# planner's torso in each launch (CmikConfig.torso_nominal: planned), its gain k_R at 3 and the
# stance feet held until takeoff (stance_feet: held). The MPC's state has no torso, so by
# default nothing tells the IK the plan's torso pitch, and the chained launches took off
# 4-31 deg behind it (seeds 0-7, medians); with these the takeoffs follow the plan's pitch and
# the relaunch into 2.0 m/s lands for 8 of 8 seeds (the default: 1 of 8), but the 2.0 -> 2.0
# relaunch then falls for 6 of 8 (docs/closed_loop.md). Not the default.
description: "Case 2, continuous, the IK's torso following the plan's: twelve chained forward jumps, 0.5 -> 2.0 m/s and down"
jumps: [forward_0.5, chained_0.5, chained_0.5, chained_1.0, chained_1.0, chained_1.0,
        chained_1.5, chained_1.5, chained_2.0, chained_2.0,
        chained_1.5_after_2.0, chained_1.0]
first_jump_at: 0.5
rest: 0.0
inertia_model: cdm
noise: true
seed: 0
cmik_overrides: {torso_nominal: planned, k_R: 3.0, stance_feet: held}
