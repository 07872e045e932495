# Case 2 (Fig. 7) jumped continuously: the command steps 0.5 -> 1.0 -> 1.5 -> 2.0 m/s as in
# case2.yaml, but only the first jump starts from standing; every later one is chained
# (cdm_planner.jumps.CHAINED): it lands into the next launch and carries the landing's speed
# into the next takeoff. The robot cannot stop from 2.0 m/s in one stance, so after the ten
# jumps the command steps down 2.0 -> 1.5 -> 1.0 m/s in two more chained jumps, and the last
# one lands and stands.
description: "Case 2, continuous: ten chained forward jumps, command 0.5 -> 1.0 -> 1.5 -> 2.0 m/s, then two to stop"
jumps: [forward_0.5, chained_0.5, chained_0.5, chained_1.0, chained_1.0, chained_1.0,
        chained_1.5, chained_1.5, chained_2.0, chained_2.0,
        chained_1.5_after_2.0, chained_1.0]
first_jump_at: 0.5
rest: 0.0
inertia_model: cdm
noise: true
seed: 0
