# supervisor_node parameters (cdm_planner/supervisor_node.py, cdm_planner/supervisor.py).
supervisor_node:
  ros__parameters:
    debounce: 0.006                # [s] a contact change must hold this long to count
    early: 0.05                    # [s] takeoff is accepted at most this long before the plan's
    min_flight: 0.1                # [s] touchdown is accepted no earlier than this after takeoff
    contact_force_threshold: 20.0  # [N] sole-frame normal force for "in contact"
    diagnostics_rate_hz: 10.0      # [Hz]
