"""Real-time CDM-MPC with non-constant centroidal inertia (Sec. III-B, Eq. 8-17) and SRBM-MPC.

Package layout only so far; the MPC core and ``mpc_node`` are the subject of the
MPC issue. The CCRBI decomposition and leg-length inertia it builds on live in
:mod:`kuavo_description.centroidal_inertia` (they are needed by the calibration).
"""
