"""The page's controls: parsing what a click sends, and the rate limit of refusals (no rclpy).

A click sends one JSON object over the websocket, ``{"control": NAME}``,
and for a cannulate goal ``{"control": "cannulate", "target": BRANCH}``.
Anything else (not JSON, not an object, an unknown control or target, a
message too long) is refused with a reason: it never reaches a service,
and never moves a motor. Nothing is sent by the page on its own: each
control is a click's.
"""

import json
from dataclasses import dataclass

# control -> what it calls: each id is also the page's button id
ESTOP, ENABLE, CLEAR_FAULT, HOME, CANNULATE, CANCEL_GOAL = 'estop', 'enable', 'clear_fault', 'home', 'cannulate', \
    'cancel_goal'
REPLAN = 'replan'   # ask navigator_node's planning query again (it moves nothing)
CONTROLS = (ESTOP, ENABLE, CLEAR_FAULT, HOME, CANNULATE, CANCEL_GOAL, REPLAN)
MAX_MESSAGE = 512   # characters: a control is a short object


class ControlError(ValueError):
    """A message from the page that is no control; says why."""


@dataclass(frozen=True)
class Control:
    name: str
    target: str = ''


def button_id(control, target=''):
    """The page's element id of a control's button (``cannulate_<target>`` per target)."""
    return f'{control}_{target}' if control == CANNULATE else control


def parse_control(text, targets):
    """The Control a websocket message asks for; ControlError for anything else.

    ``targets``: the names a cannulate goal may name (the scene's target branches).
    """
    if not isinstance(text, str):
        raise ControlError('a binary message')
    if len(text) > MAX_MESSAGE:
        raise ControlError(f'a message of {len(text)} characters (at most {MAX_MESSAGE})')
    try:
        data = json.loads(text)
    except ValueError:
        raise ControlError('not JSON') from None
    if not isinstance(data, dict):
        raise ControlError('not a JSON object')
    name = data.get('control')
    if name not in CONTROLS:
        raise ControlError(f'unknown control {name!r}')
    unknown = set(data) - {'control', 'target'}
    if unknown:
        raise ControlError(f'unknown fields {sorted(unknown)}')
    target = data.get('target', '')
    if name == CANNULATE:
        if not isinstance(target, str) or target not in targets:
            raise ControlError(f'cannulate: unknown target {target!r} (the scene has {list(targets)})')
    elif target:
        raise ControlError(f'{name}: takes no target')
    return Control(name, target if name == CANNULATE else '')


class Throttle:
    """At most one event per ``period`` s; counts the ones it let pass and the ones it held back."""

    def __init__(self, period):
        self.period = period
        self.last = -float('inf')
        self.held = 0

    def allow(self, now):
        if now - self.last < self.period:
            self.held += 1
            return False
        self.last = now
        return True
