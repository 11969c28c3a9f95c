# keyboard_node parameters with their defaults (SI units; see catheter_teleop/README.md).
keyboard_node:
  ros__parameters:
    segments: 2                   # length of the bend_velocity arrays
    key_timeout: 0.6              # s of motion after the first press of a key
    repeat_timeout: 0.15          # s of motion after each autorepeat
    rate: 50.0                    # Hz while a key is live
    max_tip_speed: 0.005          # m/s (5 mm/s)
    max_bend_rate: 0.17453292519943295  # rad/s (10 deg/s)
    max_insertion_speed: 0.002    # m/s (2 mm/s)
    insertion_enabled: false
    speed_steps: [0.25, 0.5, 1.0]
    initial_speed_step: 1
    home_service: home
    estop_service: estop
    clear_fault_service: clear_fault
    diagnostics_period: 1.0       # s
    handover_timeout: 0.2         # s a navigator command is relayed after its arrival (then a zero)
    command_timeout: 0.2          # s, kinematics_node's: a press moves once catheter_state shows a zero in force
