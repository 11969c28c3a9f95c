"""The scripted operators' one way of steering: rates proportional to the error, capped. No rclpy."""

import numpy as np


def rates_towards(settings, q, insertion, q_goal, insertion_goal):
    """(bend rates rad/s, insertion rate m/s, arrived) that take ``q`` and ``insertion`` to the goal.

    ``settings`` has ``gain`` (1/s), ``max_bend_rate``, ``max_insertion_rate``
    and the tolerances that count as arrived (``bend_tolerance`` rad,
    ``insertion_tolerance`` m): OperatorSettings and GuidedSettings alike.
    """
    s = settings
    bend = np.clip(s.gain * (q_goal - q), -s.max_bend_rate, s.max_bend_rate)
    insertion_rate = float(np.clip(s.gain * (insertion_goal - insertion),
                                   -s.max_insertion_rate, s.max_insertion_rate))
    arrived = (np.max(np.abs(q_goal - q)) <= s.bend_tolerance
               and abs(insertion_goal - insertion) <= s.insertion_tolerance)
    return bend, insertion_rate, arrived
