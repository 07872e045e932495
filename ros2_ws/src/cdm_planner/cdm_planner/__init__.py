"""Kinodynamic motion planner (paper Sec. III-A, Eq. 4-7) and the jump trajectory library.

Package layout only so far; the planner core and ``planner_node`` are the
subject of the planner issue. Depends on ``kuavo_description`` only.
"""
