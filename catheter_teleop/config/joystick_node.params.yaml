# joystick_node parameters with their defaults (SI units; see catheter_teleop/README.md).
# ros2 run catheter_teleop joystick_node --ros-args --params-file \
#   $(ros2 pkg prefix catheter_teleop)/share/catheter_teleop/config/joystick_node.params.yaml
joystick_node:
  ros__parameters:
    input: device                 # device (Linux joystick device) or joy (sensor_msgs/Joy on joy)
    device: /dev/input/js0
    reopen_interval: 1.0          # s between attempts to open a missing device
    joy_timeout: 0.5              # s without Joy before the pad counts as lost (input: joy)
    mapping: xbox                 # a name in this folder (xbox, generic_2stick) or a YAML path
    initial_mode: bend            # bend (one stick per segment) or tip
    rate: 50.0                    # Hz while the deadman is held
    max_tip_speed: 0.005          # m/s (5 mm/s)
    max_bend_rate: 0.17453292519943295  # rad/s (10 deg/s)
    max_insertion_speed: 0.002    # m/s (2 mm/s)
    insertion_enabled: false      # true only with a linear insertion stage
    speed_steps: [0.25, 0.5, 1.0]
    initial_speed_step: 1
    home_service: home
    estop_service: estop
    clear_fault_service: clear_fault
    diagnostics_period: 1.0       # s
    handover_timeout: 0.2         # s a navigator command is relayed after its arrival (then a zero)
    command_timeout: 0.2          # s, kinematics_node's: a press moves once catheter_state shows a zero in force
