"""Kinodynamic motion planner (paper Sec. III-A, Eq. 4-7) and the jump trajectory library.

So far: :mod:`.symbolic_model` (CasADi CoM, contact points and A(q) q̇ built from
the Pinocchio model tree, = Pinocchio to 1e-9), :mod:`.jumps` (jump specs and
contact schedules) and :mod:`.kinodynamic` (Eq. 7 with CasADi + IPOPT). The
in-place jump converges cold (≈ 270 iterations, ≈ 32 s here) and satisfies
Eq. (5)-(6) to 1e-6; the forward jumps do not converge yet, and the library,
warm starts, torque limits and ``planner_node`` are still to come. Depends on
``kuavo_description`` only.
"""
