estimator_node:
  ros__parameters:
    contact_force_threshold: 20.0       # [N] sole-frame normal force that means "foot in contact"
    accel_noise: 0.1                    # [m/s^2]
    contact_position_noise: 0.001       # [m] per step, stance point random walk
    swing_position_noise: 100.0         # [m] a point not in contact is forgotten
    kinematic_position_noise: 0.005     # [m]
    kinematic_velocity_noise: 0.05      # [m/s]
    ground_height_noise: 0.005          # [m]
    velocity_gate: false                # reject a stance point's velocity beyond the chi^2 bound (README)
    velocity_gate_chi2: 16.27           # chi^2(3) 99.9 % quantile
    velocity_gate_timeout: 0.1          # [s] longest rejection in a row; then the point is taken until it passes
