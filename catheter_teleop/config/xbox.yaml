# Default mapping: Xbox 360 / Xbox One / Xbox Series pad (Linux xpad driver,
# /dev/input/js*, or sensor_msgs/Joy from joy_linux). Check yours with
# `jstest /dev/input/js0`. Axis values follow sensor_msgs/Joy: stick up and
# stick left are +1; the triggers rest at +1 and read -1 fully pressed.
# Format: catheter_teleop/README.md.
name: xbox
deadzone: 0.12          # radial stick deadzone, fraction of full travel
trigger_deadzone: 0.05  # fraction of trigger travel

buttons:
  deadman: 4       # LB: hold to move, release to stop
  mode: 6          # Back (View): tip mode <-> bend mode
  estop: 1         # B
  clear_fault: 2   # X
  home: 7          # Start (Menu): straighten the catheter
  speed_up: 3      # Y
  speed_down: 0    # A
  handover: 5      # RB: hold (with the deadman, sticks at rest) to let the navigator move

# Tip mode: left stick -> lateral tip velocity in catheter_tip.
tip:
  x: {axis: 0, scale: -1.0}   # stick right -> +x
  y: {axis: 1, scale: 1.0}    # stick up -> +y

# Segment mode (the paper's way): one stick per segment, proximal first.
segments:
  - u: {axis: 0, scale: -1.0}  # segment 1, left stick: right -> +u
    v: {axis: 1, scale: 1.0}   #                        up -> +v
  - u: {axis: 3, scale: -1.0}  # segment 2, right stick: right -> +u
    v: {axis: 4, scale: 1.0}   #                         up -> +v

# Linear insertion stage (only where one is fitted).
insertion:
  forward: {axis: 5, rest: 1.0, full: -1.0}  # RT advances
  back: {axis: 2, rest: 1.0, full: -1.0}     # LT retracts
