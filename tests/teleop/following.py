"""A kinematics_node that follows every command at once, as the teleop's state machines read it.

Its catheter_state at a tick is in a following mode, stamped at that tick: a press then moves
at the first tick a command timeout after its first zero (catheter_common.arming).
"""

from types import SimpleNamespace

from catheter_common.names import MODE_BEND
from catheter_teleop.keyboard import KeyboardController

FOLLOW = object()   # a tick's default state: kinematics_node follows
TIMEOUT = 0.01      # s: the keyboard's command_timeout here, below a tick (0.02 s): one zero, then motion


def catheter_state(mode, seconds):
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return SimpleNamespace(mode=mode, header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)))


class FollowedKeyboard(KeyboardController):
    """A KeyboardController whose ticks pass a following catheter_state (unless told)."""

    def __init__(self, *args, command_timeout=TIMEOUT, **kwargs):
        super().__init__(*args, command_timeout=command_timeout, **kwargs)

    def tick(self, now, state=FOLLOW, clock=None, navigator=None):
        if state is FOLLOW:
            state = catheter_state(MODE_BEND, now if clock is None else clock)
        return super().tick(now, state, clock, navigator)
