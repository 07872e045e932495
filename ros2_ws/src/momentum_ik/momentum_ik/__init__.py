"""Centroidal-momentum IK (Eq. 18-21), landing heuristic (Eq. 22) and whole-body controller.

Package layout only so far; the cores and ``ik_node`` / ``wbc_node`` are the
subject of the IK/WBC issue.
"""
