"""MuJoCo simulation standing in for the KUAVO hardware.

So far: :mod:`.hold_controller` (the joint-PD "hold home" fallback law) and
:mod:`.drop_test` (the ROS-free standing/drop simulation the demo runs). The
``sim_node``, sensor model, disturbances and recorder are the subject of the
sim-bridge issue. Depends on ``kuavo_description`` only.
"""
