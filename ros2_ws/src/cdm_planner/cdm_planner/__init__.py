"""Kinodynamic motion planner (paper Sec. III-A, Eq. 4-7) and the jump trajectory library.

So far: :mod:`.symbolic_model` (CasADi CoM, contact points and A(q) q̇ built from
the Pinocchio model tree, = Pinocchio to 1e-9), :mod:`.jumps` (jump specs and
contact schedules) and :mod:`.kinodynamic` (Eq. 7 with CasADi + IPOPT, built once
per contact schedule, targets as parameters). Solved cold here: forward 0.5 / 1.0
/ 1.5 m/s in 10-15 IPOPT iterations (0.5-1 s after the first build), forward
2.0 m/s in ≈ 320 and the in-place jump in ≈ 380 (≈ 14-21 s); warm starts from a
neighbouring solution do not help yet. The library files, torque limits and
``planner_node`` are still to come. Depends on ``kuavo_description`` only.
"""
