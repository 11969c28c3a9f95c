# The insertion stage of the handle, for every node that has one: kinematics_node,
# sim_node and driver_node read the same insertion_* parameters with the same meaning.
# A node ignores the keys it does not declare (the driver-only ones below, for example).
#   ros2 run catheter_sim sim_node --ros-args --params-file \
#     $(ros2 pkg prefix catheter_common)/share/catheter_common/config/insertion_stage.yaml
# A later --params-file overrides an earlier one: pass this one after a node's defaults
# (driver.yaml and kinematics.yaml say '' = no stage) and before values of your own for
# the stage (the demo puts a scene's insertion_limits on top).
/**:
  ros__parameters:
    insertion_joint: insertion          # joint name in rack_command / joint_states ('' = no stage)
    insertion_limits: [-0.05, 0.30]     # m along catheter_base +z, [lower, upper], from the
                                        # calibrated pose (the driver needs lower <= 0 <= upper)
    insertion_max_speed: 0.01           # m/s: kinematics' limit, the Profile Velocity of the
                                        # simulator and of the servo (driver: 0 = servo limit)
    insertion_max_acceleration: 0.1     # m/s^2, sim_node's Profile Acceleration of the stage
    # driver_node only: the stage's servo on the racks' bus
    insertion_id: 5                     # Dynamixel ID
    insertion_direction: 1              # +1/-1: servo rotation sign that advances the stage
    insertion_travel_per_rev: 0.008     # m of stage per servo revolution (lead screw lead)
