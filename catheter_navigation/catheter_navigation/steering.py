"""The scripted operators' one way of steering: rates proportional to the error, capped. No rclpy."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SteeringSettings:
    """What every steering loop of the stack shares: the navigator's (CannulationSettings) and the scripted
    operator's (OperatorSettings) extend it."""
    gain: float = 2.0                  # 1/s: rate = gain * error
    max_bend_rate: float = 0.5         # rad/s per bending-vector component
    max_insertion_rate: float = 0.01   # m/s
    bend_tolerance: float = 0.01       # rad: close enough to a bend goal
    insertion_tolerance: float = 0.0005  # m
    dwell_time: float = 0.5            # s held at a target before it counts (a goal succeeds, the next begins)


def rates_towards(settings, q, insertion, q_goal, insertion_goal):
    """(bend rates rad/s, insertion rate m/s, arrived) that take ``q`` and ``insertion`` to the goal.

    ``settings``: a SteeringSettings (``gain``, the rate caps, and the
    tolerances that count as arrived).
    """
    s = settings
    bend = np.clip(s.gain * (q_goal - q), -s.max_bend_rate, s.max_bend_rate)
    insertion_rate = float(np.clip(s.gain * (insertion_goal - insertion),
                                   -s.max_insertion_rate, s.max_insertion_rate))
    arrived = (np.max(np.abs(q_goal - q)) <= s.bend_tolerance
               and abs(insertion_goal - insertion) <= s.insertion_tolerance)
    return bend, insertion_rate, arrived
