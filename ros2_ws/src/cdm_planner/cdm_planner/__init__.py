"""Kinodynamic motion planner (paper Sec. III-A, Eq. 4-7) and the jump trajectory library.

So far: :mod:`.symbolic_model` (CasADi CoM, contact points and A(q) q̇ built from
the Pinocchio model tree, = Pinocchio to 1e-9), :mod:`.jumps` (jump specs and
contact schedules) and :mod:`.kinodynamic` (Eq. 7 with CasADi + IPOPT, built once
per contact schedule, targets as parameters, IPOPT warm starts with multipliers).
The library files, the torque check, command validation and ``planner_node`` are
still to come. Depends on ``kuavo_description`` only.
"""
