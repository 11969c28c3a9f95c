"""Where the catheter must be to enter a branch: a small inverse-kinematics solve.

The scripted operator of the demo (and the task tests) ask: which bending
vectors and insertion put the tip inside a branch, heading along its axis?
The solve itself is the model's inverse kinematics
(``catheter_kinematics.inverse``); this module picks the tip points and
starts to try. No rclpy here.
"""

import numpy as np

from catheter_kinematics.inverse import solve_tip_pose
from catheter_navigation.lumen import branch_entered


def plan_branch_entry(model, scene, branch):
    """(q, insertion) that put the tip inside ``branch``, heading along it, or None.

    Tries tip points along the branch axis and starts that bend every
    segment towards the branch (in each segment's own frame) with different
    shares of the turn; keeps the solution with the least heading error.
    """
    azimuth = np.arctan2(branch.direction[1], branch.direction[0])
    best = None
    for fraction in (0.3, 0.5, 0.7, 0.9):
        point = branch.point(branch.ostium + fraction * branch.length)
        for proximal_share in (0.5, 0.3, 0.7):
            shares = np.full(model.n_segments, (1.0 - proximal_share) / max(1, model.n_segments - 1))
            shares[0] = proximal_share
            start = np.append(model.bend_towards(shares * branch.turn, azimuth),
                              np.mean(scene.insertion_limits))
            q, insertion, error = solve_tip_pose(model, point, branch.direction, scene.insertion_limits, start)
            tip = model.forward_kinematics(q, insertion)[-1]
            if (branch_entered(branch, tip[:3, 3], tip[:3, 2], scene.heading_tolerance)
                    and (best is None or error < best[2])):
                best = (q, insertion, error)
    return None if best is None else (best[0], best[1])
