# Case 2 (case2.yaml) with the IK's stance points held at their knot through the plan's last
# stance interval (CmikConfig.stance_feet: held). With the default ("planned") the IK follows
# the MPC's rho of a lifting foot toward the first flight knot and lifts the feet 10 ms before
# takeoff while the WBC's QP holds them down; the WBC's joint PD on that reference pulls the
# heels off the floor and the forward launches leave short of the plan's pitch momentum.
# Not the default: the continuous Case 2's 2.0 -> 2.0 m/s relaunch then falls (docs/closed_loop.md).
description: "Case 2 with the IK's stance feet held until takeoff: ten forward jumps, 0.5 -> 1.0 -> 1.5 -> 2.0 m/s"
jumps: [forward_0.5, forward_0.5, forward_0.5, forward_1.0, forward_1.0, forward_1.0,
        forward_1.5, forward_1.5, forward_2.0, forward_2.0]
first_jump_at: 0.5
rest: 0.0
inertia_model: cdm
noise: true
seed: 0
cmik_overrides: {stance_feet: held}
