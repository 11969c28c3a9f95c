"""What the two teleop state machines share (no rclpy): the gamepad's
(:mod:`catheter_teleop.gamepad`) and the keyboard's (:mod:`catheter_teleop.keyboard`).

- the commands, in SI units: :class:`TipCommand` in m/s in the
  ``catheter_tip`` frame, :class:`BendCommand` in rad/s (and m/s for
  insertion), and the speeds at full deflection (:class:`Limits`);
- the zeros sent before the first motion command (:class:`Arming`);
- the service calls a tick may ask for (``ACTION_*``);
- the supervision states (the constants of ``catheter_msgs/Supervision``);
- what one tick asks the node to do (:class:`StepOutput`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

#: s of zero commands a deadman press (the keyboard: a first motion key) sends before
#: motion: kinematics_node re-arms on any one of them, even when busy for that long
ARMING_TIME = 0.1
#: s after a press from which motion goes out even with no zero acknowledged, while a
#: subscriber is matched: one that died without a goodbye (SIGKILL) stays matched, and
#: silent, until the middleware's lease on it expires, and must not hold the operator
#: for that long
ARMING_PATIENCE = 1.0


def arming_ticks(rate: float) -> int:
    """Ticks of ARMING_TIME at ``rate`` Hz, at least one."""
    return max(1, math.ceil(ARMING_TIME * rate - 1e-9))


def arming_patience(rate: float) -> int:
    """Ticks of ARMING_PATIENCE at ``rate`` Hz."""
    return math.ceil(ARMING_PATIENCE * rate - 1e-9)


class Arming:
    """The zeros a teleop sends before its first motion command.

    ``ticks`` zeros, then motion, but only once a tick after the first was
    *heard* (the receivers had acknowledged everything sent before it):
    until then the zeros go on. DDS discovery is not symmetric: a publisher
    can see kinematics_node's subscription before that subscription takes
    its samples, and a zero that arrives nowhere re-arms nothing. From
    ``patience`` ticks after the start a tick counts as heard anyway (None:
    never), see ARMING_PATIENCE.
    """

    def __init__(self, ticks: int, patience: int | None = None) -> None:
        if ticks < 1:
            raise ValueError(f'arming_ticks must be >= 1, got {ticks}')
        self.ticks = ticks
        self.patience = patience
        self._left = 0         # zeros still due
        self._active = False   # between a start() and the first motion
        self._since = 0        # ticks since the start
        self._heard = False    # a tick since the start was heard

    @property
    def active(self) -> bool:
        """Sending zeros: motion waits (a diagnostic value)."""
        return self._active

    def start(self) -> None:
        self._left, self._active, self._since, self._heard = self.ticks, True, 0, False

    def stop(self) -> None:
        self._left, self._active = 0, False

    def zero_due(self, heard: bool | None) -> bool:
        """Whether this tick sends a zero rather than the motion command.

        ``heard`` None: nobody is subscribed, so nobody can be silent either:
        the patience does not run out (a restarted teleop's first press waits
        for discovery, however long it takes).
        """
        if not self._active:
            return False
        if self._since > 0:  # at the start tick, heard speaks of what came before the press
            self._heard |= bool(heard)
        if self.patience is not None and self._since >= self.patience and heard is not None:
            self._heard = True
        self._since += 1
        if self._left > 0:
            self._left -= 1
            return True
        self._active = not self._heard
        return self._active


ACTION_ESTOP = 'estop'
ACTION_CLEAR_FAULT = 'clear_fault'
ACTION_HOME = 'home'


@dataclass(frozen=True)
class Limits:
    """Full-deflection speeds at speed scale 1, SI units.

    Attributes
    ----------
    max_tip_speed : float
        Lateral tip speed in m/s (tip mode; a full stick gives this norm).
    max_bend_rate : float
        Norm of one segment's bending-vector rate (u, v) in rad/s.
    max_insertion_speed : float
        Linear stage speed in m/s.
    """

    max_tip_speed: float
    max_bend_rate: float
    max_insertion_speed: float

    def __post_init__(self) -> None:
        for name in ('max_tip_speed', 'max_bend_rate', 'max_insertion_speed'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a finite number > 0, got {value}')


@dataclass(frozen=True)
class TipCommand:
    """Tip velocity in m/s in ``catheter_tip``: x, y lateral as the operator
    sees the tip; z carries the insertion stage rate (positive advances)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.x == 0.0 and self.y == 0.0 and self.z == 0.0


@dataclass(frozen=True)
class BendCommand:
    """Per-segment bending-vector rates in rad/s (proximal first) and the
    insertion stage rate in m/s (positive advances)."""

    u_rates: tuple[float, ...]
    v_rates: tuple[float, ...]
    insertion_rate: float = 0.0

    @classmethod
    def zero(cls, segments: int) -> 'BendCommand':
        return cls((0.0,) * segments, (0.0,) * segments, 0.0)

    @property
    def is_zero(self) -> bool:
        return not any(self.u_rates) and not any(self.v_rates) and self.insertion_rate == 0.0


Command = Union[TipCommand, BendCommand]


# catheter_msgs/msg/Supervision's states (a test checks they match)
IDLE = 0       # nothing moves: no deadman, or nothing commanded and no handover
OPERATOR = 1   # the operator's own sticks or keys command motion
AUTONOMY = 2   # handed over: the navigator's commands are relayed
STATE_NAMES = {IDLE: 'IDLE', OPERATOR: 'OPERATOR', AUTONOMY: 'AUTONOMY'}


@dataclass
class StepOutput:
    """What one tick asks the node to do, in order."""

    commands: list[Command] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
