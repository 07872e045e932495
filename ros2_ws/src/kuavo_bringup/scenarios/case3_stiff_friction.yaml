# case3 with the soles' friction at 0.002 s instead of MuJoCo's 0.02 s
# (SimConfig.sole_friction_timeconst; the normal contact stays 0.02 s). MuJoCo's friction rows
# leave out the contact point's J̇q̇, so on 0.02 s the soles creep back at 0.08–0.20 m/s while
# the legs extend in a launch; at 0.002 s at 0.01–0.03 m/s. Everything else, the controllers
# included, is case3's. Measured in-process, seeds 0–7 (docs/closed_loop.md). Not the default:
# with it the continuous Case 2 lands fewer of its jumps within 30°.
description: "Case 3 on non-creeping soles: three 0.2 m in-place jumps, noise on, the soles' friction 0.002 s"
jumps: [in_place_0.2, in_place_0.2, in_place_0.2]
first_jump_at: 0.5
rest: 0.3
inertia_model: cdm
noise: true
seed: 0
sim_overrides: {sole_friction_timeconst: 0.002}
