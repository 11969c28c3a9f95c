"""The arming rule: when a client's press of kinematics_node is taken, read off catheter_state; no rclpy.

kinematics_node ignores motion after its start and after a command timeout
until a zero command arrives (docs/design.md, Safety rules). So a client
presses as a deadman press does: zeros, then motion. It cannot count an
acknowledged zero as taken: kinematics_node's subscription keeps one sample,
and motion published before its executor took the zero replaces it. What it
can read is catheter_state: one stamped a command timeout after the first
zero, in a following mode, can only follow one of those zeros
(:func:`zero_in_force`). One in hold after that means kinematics_node timed
out (it or the client stalled) and waits for a fresh press
(:func:`press_lost`). :class:`Press` runs the rule tick by tick for a client
(the teleop nodes, navigator_node, the scripted operator,
calibrate_transmission).
"""

from __future__ import annotations

import math

from catheter_common.names import MODE_BEND, MODE_HOLD, MODE_TIP
from catheter_common.stamps import stamp_seconds

FOLLOWING_MODES = (MODE_BEND, MODE_TIP)
#: s, kinematics_node's default command_timeout: a client that cannot read it presses for this long
COMMAND_TIMEOUT = 0.2
#: s of hold while motion is commanded, after a press was in force, before a client presses again
#: (not the teleop: only the operator's fresh press re-arms a deadman)
REARM_AFTER = 0.3
#: what a client that presses again logs, once per re-arm, when it commands motion
REARM_NOTE = 'kinematics_node holds: sending a zero to arm it again'
#: what a client that does not press again (a teleop) logs, once per loss, when it commands motion
PRESS_AGAIN_NOTE = 'kinematics_node holds (a command timeout): release and press again to move'


def zero_in_force(state, pressed_at: float, command_timeout: float) -> bool:
    """Whether catheter_state ``state`` (or None) shows a zero sent since ``pressed_at`` (s) in force."""
    return (state is not None and state.mode in FOLLOWING_MODES
            and stamp_seconds(state.header.stamp) >= pressed_at + command_timeout)


def press_lost(state, since: float, command_timeout: float) -> bool:
    """Whether ``state`` shows kinematics_node holding, stamped more than a command timeout after
    ``since`` (s, when the press or the motion began): it timed out (it or the client stalled)
    and waits for a fresh press."""
    return (state is not None and state.mode == MODE_HOLD
            and stamp_seconds(state.header.stamp) > since + command_timeout)


class Press:
    """A client's press of kinematics_node, fed the newest catheter_state at each tick.

    After :meth:`start` (a deadman press, a goal's start), :meth:`zero_due`
    says a zero is due until catheter_state shows one in force; then motion
    may go out. When catheter_state shows kinematics_node holding after that
    (:func:`press_lost`) for REARM_AFTER while the client commands motion,
    a client with ``rearm`` presses again (the zeros go again), and
    :attr:`note` says REARM_NOTE at that tick; one without (a teleop: only a
    fresh deadman press re-arms, so a link that comes back moves nothing by
    itself) sends motion on, and :attr:`note` says PRESS_AGAIN_NOTE once.
    :meth:`stop` ends the press (a release).

    ``command_timeout`` must not be below kinematics_node's (s): a shorter
    one could count an older command in force as the press's. ``now`` is
    seconds of the clock that stamps the client's commands (the node's),
    read at the tick, before the tick's command is stamped.
    """

    def __init__(self, command_timeout: float = COMMAND_TIMEOUT, rearm: bool = True) -> None:
        if not (math.isfinite(command_timeout) and command_timeout > 0.0):
            raise ValueError(f'command_timeout must be > 0 s, got {command_timeout}')
        self.command_timeout = command_timeout
        self.rearm = rearm
        self._pressing = False          # zeros due: motion waits
        self._armed = False             # a zero of this press was in force
        self._pressed_at: float | None = None   # s: the press's first zero (None: not sent yet)
        self._held_since: float | None = None   # s: kinematics_node holds while motion is commanded
        self._lost = False              # told PRESS_AGAIN_NOTE for this press
        self.rearms = 0                 # presses again after kinematics_node held, in all
        self.note: str | None = None    # what to log at this tick, if anything

    @property
    def pressing(self) -> bool:
        """Zeros are due: the press is not taken yet (a diagnostic value)."""
        return self._pressing

    @property
    def armed(self) -> bool:
        """A zero of the press was in force; motion goes out."""
        return self._armed

    @property
    def pressed_at(self) -> float | None:
        """s: the first zero of the press under way, or of the one in force (None: none sent)."""
        return self._pressed_at

    @property
    def lost(self) -> bool:
        """kinematics_node held after the press was in force (only without ``rearm``)."""
        return self._lost

    def start(self) -> None:
        """A fresh press: zeros from the next :meth:`zero_due` on."""
        self._pressing, self._armed, self._pressed_at = True, False, None
        self._held_since, self._lost = None, False

    def stop(self) -> None:
        """Released: nothing is due until the next :meth:`start`."""
        self._pressing, self._armed, self._pressed_at = False, False, None
        self._held_since, self._lost = None, False

    def zero_due(self, state, now: float, moving: bool = True) -> bool:
        """Whether this tick sends a zero instead of motion.

        ``state``: the newest catheter_state (None: none yet); ``now``: s;
        ``moving``: whether the client commands motion at this tick.
        """
        self.note = None
        if self._armed:
            if not (moving and press_lost(state, self._pressed_at, self.command_timeout)):
                self._held_since = None
                return False
            if self._held_since is None:
                self._held_since = now
            if now - self._held_since < REARM_AFTER:
                return False
            if not self.rearm:
                if not self._lost:
                    self._lost, self.note = True, PRESS_AGAIN_NOTE
                return False
            self.start()
            self.rearms += 1
            self.note = REARM_NOTE
        if not self._pressing:
            return False
        if self._pressed_at is None:
            self._pressed_at = now   # this tick's zero is stamped at now or later
            return True
        if zero_in_force(state, self._pressed_at, self.command_timeout):
            self._pressing, self._armed = False, True
            return False
        return True
