# driver_node parameters: ros2 run catheter_driver driver_node --ros-args --params-file \
#   $(ros2 pkg prefix catheter_driver)/share/catheter_driver/config/driver.yaml
/**:
  ros__parameters:
    port: /dev/ttyUSB0            # U2D2; the emulator's link is /tmp/ttyDXL
    baud: 1000000                 # bit/s, Baud Rate(8) = 3
    ids: [1, 2, 3, 4]
    actuator_names: [rack_1, rack_2, rack_3, rack_4]
    directions: [1, 1, 1, 1]
    pinion_module: 0.0005         # m
    pinion_teeth: 20
    calibration_file: ~/.ros/catheter_driver/calibration.yaml
    travel: 0.03                  # m, each way
    current_limit: 1.0            # A, tendon-tension limit
    max_speed: 0.05               # m/s rack speed
    max_goal_step: 0.002          # m
    control_rate: 100.0           # Hz
    stepping: event               # a new rack_command's goals at once; timer: each cycle
    status_rate: 2.0              # Hz
    error_tolerance: 0.5          # s
    watchdog_timeout: 0.1         # s
    return_delay: 0               # us
    operating_mode: current_based_position
    safe_state_on_exit: hold
    estop_action: hold
    enable_on_start: false
    # insertion stage: one more servo on the bus ('' = none fitted); the same
    # insertion_* names as kinematics_node's and sim_node's (the shared stage file:
    # catheter_common/config/insertion_stage.yaml)
    insertion_joint: ''
    insertion_id: 5
    insertion_direction: 1
    insertion_travel_per_rev: 0.008   # m per servo revolution (lead)
    insertion_limits: [-0.05, 0.30]   # m from the calibrated pose
    insertion_max_speed: 0.01         # m/s, Profile Velocity (0 = servo limit)
