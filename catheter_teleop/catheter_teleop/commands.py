"""What the two teleop state machines share (no rclpy): the gamepad's
(:mod:`catheter_teleop.gamepad`) and the keyboard's (:mod:`catheter_teleop.keyboard`).

- the commands, in SI units: :class:`TipCommand` in m/s in the
  ``catheter_tip`` frame, :class:`BendCommand` in rad/s (and m/s for
  insertion), and the speeds at full deflection (:class:`Limits`);
- the press before the first motion command (:func:`deadman_press`);
- the service calls a tick may ask for (``ACTION_*``);
- the supervision states (the constants of ``catheter_msgs/Supervision``);
- what one tick asks the node to do (:class:`StepOutput`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

from catheter_common.arming import COMMAND_TIMEOUT, Press


def deadman_press(command_timeout: float = COMMAND_TIMEOUT) -> Press:
    """The press a deadman press (the keyboard: a first key) starts: zeros until catheter_state
    shows one in force, then motion; never pressed again by itself, so a stream that comes back
    (a restored link) moves nothing until the operator presses again (catheter_common.arming)."""
    return Press(command_timeout, rearm=False)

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
