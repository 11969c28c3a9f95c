"""Where the catheter must be to enter a branch: a small inverse-kinematics solve.

The scripted operator of the demo (and the task tests) ask: which bending
vectors and insertion put the tip inside a branch, heading along its local
tangent? The solve itself is the model's inverse kinematics
(``catheter_kinematics.inverse``); this module picks the tip points and
starts to try. It also holds the geometry the navigator and the scoring
share: an ostium's foot on its parent's centreline, a graft in a branch's
way and the rule through its fenestration, and the reach verdict's words
per access. No rclpy here.
"""

import math

import numpy as np

from catheter_kinematics.inverse import solve_tip_pose
from catheter_navigation.lumen import branch_entered


NO_POSE = 'no pose within the bend and insertion limits enters it'


def local_tangent(branch, s):
    """The branch's unit tangent at arc length ``s`` from its origin, kept within its modelled part
    (ostium to far end): the way a tip there should head."""
    return branch.centreline.tangent_at(float(np.clip(s, branch.ostium, branch.ostium + branch.length)))


def ostium_foot(scene, branch):
    """(foot, outward): the arc length (m) along the parent's centreline of ``branch``'s ostium centre,
    and the unit way from there to the branch (its direction less its part along the parent's local
    tangent)."""
    parent = {v.name: v for v in scene.vessels}[branch.parent].centreline
    (foot,), _ = parent.project(branch.point(branch.ostium))
    tangent = parent.tangent_at(foot)
    outward = branch.direction - np.dot(branch.direction, tangent) * tangent
    return float(foot), outward / np.linalg.norm(outward)


def outward_azimuth(scene, branch):
    """rad about catheter_base z: the way from the parent's centreline to the branch at its ostium."""
    _, outward = ostium_foot(scene, branch)
    return math.atan2(outward[1], outward[0])


def covering_graft(scene, branch):
    """(graft, fenestration) when ``branch`` lies behind a stent graft of ``scene``: its centreline leaves
    the graft's lumen on its way out of the parent; fenestration is the graft's opening for it, or None
    (the graft covers it). (None, None) when no graft is in the way."""
    ostium = branch.point(branch.ostium)
    for graft in scene.grafts:
        for hole in graft.fenestrations:
            if hole.target == branch.name:
                return graft, hole
        line = graft.centreline
        (s,), _ = line.project(ostium)
        if 0.0 <= s <= line.length and line.signed_distances(branch.origin)[0] < 0.0 \
                and line.signed_distances(ostium)[0] > 0.0:
            return graft, None
    return None, None


def graft_crossings(graft, points):
    """The points (m) where the polyline ``points`` ((N, 3) m, base to tip) crosses ``graft``'s wall: from
    inside its lumen to outside or back, within its extent (not through its open ends)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    line = graft.centreline
    depth = line.signed_distances(points)
    found = []
    for i in np.nonzero((depth[:-1] <= 0.0) != (depth[1:] <= 0.0))[0]:
        crossing = points[i] + depth[i] / (depth[i] - depth[i + 1]) * (points[i + 1] - points[i])
        (s,), _ = line.project(crossing)
        if 0.0 <= s <= line.length:
            found.append(crossing)
    return found


def through_its_fenestration(scene, branch, backbone):
    """True unless a graft stands in the way of ``backbone`` ((N, 3) m, base to tip) into ``branch``: no
    graft covers the branch, or the backbone crosses that graft's wall only within the branch's
    fenestration (and does cross it). A branch a graft covers without one is never entered."""
    graft, hole = covering_graft(scene, branch)
    if graft is None:
        return True
    if hole is None:
        return False
    crossings = graft_crossings(graft, backbone)
    return bool(crossings) and all(np.linalg.norm(c - hole.centre) <= hole.radius for c in crossings)


def why_unplanned(scene, branch, model=None):
    """Why no kinematic pose enters ``branch`` (plan_branch_entry gave None), in words; with ``model``, a
    turn beyond its bends' sum says so (and the turn from the scene's other accesses)."""
    graft, hole = covering_graft(scene, branch)
    if graft is not None and hole is None:
        return f'behind the graft {graft.name}, which has no fenestration for it'
    why = NO_POSE if graft is None else f'{NO_POSE} through its fenestration in {graft.name}'
    too_far = '' if model is None else turn_verdict(scene, branch, float(np.sum(model.max_bend)))
    return f'{why}: {too_far}' if too_far else why


def turn_verdict(scene, branch, bends, margin=0.0, margin_words=''):
    """The reach verdict on ``branch``'s turn from the scene's access when it is more than ``bends`` (rad,
    the bend limits' sum) + ``margin`` (rad; ``margin_words`` say why), naming the turn from the other
    accesses the scene allows too; '' when it is not."""
    if branch.turn <= bends + margin:
        return ''
    limit = f"the bends' {math.degrees(bends):.0f} deg (both at their limits)"
    if margin:
        limit += f' + {math.degrees(margin):.0f} deg{margin_words}'
    others = ''.join(f'; {access_words(scene, access)} it is {math.degrees(turn):.0f} deg'
                     for access, turn in other_access_turns(scene, branch))
    return f'its turn {access_words(scene)} is {math.degrees(branch.turn):.0f} deg, more than {limit}{others}'


def access_words(scene, access=None):
    """'from the left_iliac access', 'from above (the aorta access)': ``access`` (an Access; None: the
    scene's own), as a reach verdict says it."""
    if access is None:
        if not scene.access:
            return 'from the stage'
        name, from_above = scene.access, scene.access_from_above
    else:
        name, from_above = access.name, access.from_above
    return f'from above (the {name} access)' if from_above else f'from the {name} access'


def other_access_turns(scene, branch):
    """(Access, rad) for every other access ``scene``'s file allows: the turn the tip would make into
    ``branch`` from there (the distal angle from above, 180 deg less it from the groin)."""
    return [(a, branch.turn if a.from_above == scene.access_from_above else math.pi - branch.turn)
            for a in scene.accesses if a.name != scene.access]


def plan_branch_entry(model, scene, branch):
    """(q, insertion) that put the tip inside ``branch``, heading along it, or None.

    Tries tip points along the branch's centreline, heading along its local
    tangent there, and starts that bend every segment towards the branch
    (in each segment's own frame) with different shares of the turn; keeps
    the solution with the least heading error. Behind a graft, the
    backbone must pass its wall through the branch's fenestration; a branch
    a graft covers (no fenestration) has none.
    """
    graft, hole = covering_graft(scene, branch)
    if graft is not None and hole is None:
        return None
    points_per_segment = 10
    azimuth = outward_azimuth(scene, branch)
    best = None
    for fraction in (0.3, 0.5, 0.7, 0.9):
        s = branch.ostium + fraction * branch.length
        point, heading = branch.point(s), local_tangent(branch, s)
        for proximal_share in (0.5, 0.3, 0.7):
            shares = np.full(model.n_segments, (1.0 - proximal_share) / max(1, model.n_segments - 1))
            shares[0] = proximal_share
            start = np.append(model.bend_towards(shares * branch.turn, azimuth),
                              np.mean(scene.insertion_limits))
            q, insertion, error = solve_tip_pose(model, point, heading, scene.insertion_limits, start)
            tip = model.forward_kinematics(q, insertion)[-1]
            if (branch_entered(branch, tip[:3, 3], tip[:3, 2], scene.heading_tolerance)
                    and (best is None or error < best[2])
                    and (graft is None or through_its_fenestration(
                        scene, branch, model.backbone_points(q, points_per_segment, insertion)))):
                best = (q, insertion, error)
    return None if best is None else (best[0], best[1])
