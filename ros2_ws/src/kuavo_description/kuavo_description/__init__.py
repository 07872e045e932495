"""KUAVO robot description: Table I parameters, generated URDF + MJCF, loaders, k_ξ calibration.

Core modules (no ROS): :mod:`.parameters`, :mod:`.model_builder`, :mod:`.model`,
:mod:`.centroidal_inertia`, :mod:`.calibration`. Node: :mod:`.description_node`.
"""
