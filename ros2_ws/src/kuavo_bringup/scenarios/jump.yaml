# One in-place jump, sensor noise off: what the loop lands today (the demo's jumping part).
description: in-place jump from the trajectory library, estimator on, sensor noise off
jumps: [in_place]
first_jump_at: 0.5   # [s]
rest: 0.3            # [s] standing after the plan ends
inertia_model: cdm   # cdm | srbm
noise: false
seed: 0
