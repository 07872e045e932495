description_node:
  ros__parameters:
    # Which description to latch on /robot_description: "urdf" (the standard
    # robot_state_publisher payload) or "mjcf" (the MuJoCo robot file).
    format: urdf
