# Example mapping: a generic two-stick USB pad (DirectInput layout, e.g.
# Logitech F310 with its switch on D, and most "USB Gamepad" clones).
# Button labels and numbers vary between pads: check with
# `jstest /dev/input/js0` and edit. Format: catheter_teleop/README.md.
name: generic_2stick
deadzone: 0.15   # cheap sticks rest further from centre

buttons:
  deadman: 4       # L1: hold to move, release to stop
  mode: 8          # Select / Back
  estop: 2         # the right-hand face button (3 / B / circle)
  clear_fault: 0   # 1 / X / square
  home: 9          # Start
  speed_up: 3      # 4 / Y / triangle
  speed_down: 1    # 2 / A / cross
  handover: 5      # R1: hold (with the deadman, sticks at rest) to let the navigator move

tip:
  x: {axis: 0, scale: -1.0}   # left stick right -> +x of catheter_tip
  y: {axis: 1, scale: 1.0}    # left stick up -> +y

segments:
  - u: {axis: 0, scale: -1.0}  # segment 1: left stick
    v: {axis: 1, scale: 1.0}
  - u: {axis: 2, scale: -1.0}  # segment 2: right stick
    v: {axis: 3, scale: 1.0}

# Digital L2 / R2 buttons drive the insertion stage at full (scaled) speed.
insertion:
  forward: {button: 7}   # R2
  back: {button: 6}      # L2
