"""Kinodynamic motion planner (paper Sec. III-A, Eq. 4-7) and the jump trajectory library.

So far: :mod:`.symbolic_model`, CasADi expressions of the CoM, contact points and
centroidal momentum A(q) q̇ built from the Pinocchio model tree (checked against
Pinocchio to 1e-9). The trajectory optimisation, the library and ``planner_node``
are still to come. Depends on ``kuavo_description`` only.
"""
