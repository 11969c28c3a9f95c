# Defaults of kinematics_node (catheter_kinematics). SI units: m, rad, s.
# ros2 run catheter_kinematics kinematics_node --ros-args --params-file \
#   $(ros2 pkg prefix catheter_kinematics)/share/catheter_kinematics/config/kinematics.yaml
# See catheter_kinematics/README.md for the model and where each value comes from.
kinematics_node:
  ros__parameters:
    # --- robot description: 2 segments, 4 racks (docs/design.md) ---
    # Our choice (the paper gives none): 70 + 50 mm, the 12 cm steerable tip of
    # the paper's FEM study, the softer distal segment the shorter.
    segment_lengths: [0.070, 0.050]
    # Segment 2's frame is turned +45 deg about z from segment 1's tip (paper).
    segment_offsets: [0.0, 0.7853981633974483]
    # 200 um channels on a 2 mm body around a 1.1 mm lumen: about 0.78 mm (paper).
    pitch_radii: [0.00078, 0.00078]
    # 38 deg and 36 deg (paper).
    bend_limits: [0.6632251157578452, 0.6283185307179586]
    # calibrate: share of the distal bend each segment takes on (the distal one: 0)
    bend_carryover: [0.0, 0.0]
    actuator_names: [rack_1, rack_2, rack_3, rack_4]
    actuator_segments: [1, 1, 2, 2]          # 1-based segment where the pair ends
    # first tendon of each pair at 0 / 90 deg of its segment's frame
    actuator_angles: [0.0, 1.5707963267948966, 0.0, 1.5707963267948966]
    actuator_directions: [1, 1, 1, 1]        # +1: positive rack pulls the first tendon
    transmission_gains: [1.0, 1.0, 1.0, 1.0] # calibrate: share of rack motion that bends its segment
    backlash: [0.0, 0.0, 0.0, 0.0]           # m of rack travel; calibrate per pair
    pretension_stretch: [0.0, 0.0, 0.0, 0.0] # m of rack travel: the pairs' pretension; calibrate
    rack_travel: [0.03, 0.03, 0.03, 0.03]    # +/-30 mm: the 6 cm rack travel (paper)
    # Our choice: 1 mm/s, about 1.3 rad/s of bend at 0.78 mm pitch radius.
    rack_speed_limit: [0.001, 0.001, 0.001, 0.001]

    # --- control ---
    rate: 100.0               # Hz, rack_command and catheter_state
    stepping: event           # a new command steps at once; timer: at rate only
    command_timeout: 0.2      # s: an older command counts as zero
    startup_timeout: 10.0     # s: complain when no joint_states arrived by then
    damping: 0.001            # m/rad, damped least squares (0.005 turned sideways commands up to 11 deg)
    segment_weights: [4.0, 1.0]  # proximal moves 4x costlier: distal steers, proximal follows
    following_window: 0.0002  # m a commanded rack may run ahead of the measured one
    home_speed: 0.3           # rad/s while homing (the insertion stays)
    backlash_take_up_share: 0.8  # least share of a reversing rack's speed that takes up its play first
    max_tip_speed: 0.05       # m/s: faster tip_velocity is refused
    max_bend_rate: 5.0        # rad/s: faster bend_velocity is refused
    diagnostics_period: 1.0   # s
    link_age_warn: 0.05       # s: the link diagnostic warns of older commands (stamp to arrival)
    link_gap_warn: 0.1        # s: ... and of gaps between commands in motion

    # --- insertion stage along catheter_base +z ('' = none); travel and speed
    # as the simulator's stage ---
    insertion_joint: ''
    insertion_limits: [-0.05, 0.30]   # m
    insertion_max_speed: 0.01         # m/s
    insertion_following_window: 0.005 # m the commanded stage may run ahead of the measured

    # --- closed loop on a tracker's tip_pose (catheter_base), tip-velocity commands only ---
    tip_feedback: none                 # none | tip_pose
    tip_pose_timeout: 0.25             # s: an older newest tip_pose opens the loop
    tip_feedback_gain: 2.0             # 1/s: correction speed per m of tip error
    tip_feedback_max_speed: 0.005      # m/s: the largest correction
    tip_feedback_max_error: 0.003      # m the reference tip may lead the measured one
    tip_feedback_max_jump: 0.01        # m between two samples: more is a fault (opens the loop)
    tip_feedback_rejoin: 5             # consistent samples after a fault before it closes again
    tip_feedback_deadband: 0.0002      # m: an error within this is the tracker's noise
    tip_feedback_smoothing: 0.1        # s: smoothing of the measured tip (0: none)
