"""The navigator's plan before it moves: which ways into a branch the map, the stage and the bends allow,
what the catheter's model predicts of each, and the reach verdict. No rclpy.

A way in (:class:`Attempt`) is a strategy (slide up the parent's wall under
the ostium, or pull back down it from past the ostium), where it starts
along the parent and how far the bends' sum exceeds the branch's turn. The
planner (:func:`plan_approach`) searches a grid of them, keeps those whose
start the stage reaches, and predicts each with the kinematic model laid
on the access path (the bending section's base where the stage puts it,
turned with the path: ``access_path.AccessPath``): the lean that puts the
tip on the parent's wall at the branch's azimuth, the tip's sweep along
that wall over the slide's travel, where it meets the ostium, the turn into
the branch there, and how far the predicted backbone lies past the walls on
the way (:class:`Prediction`). The ways in that the model predicts to enter
come first, in the reactive entry's own order; those it does not (the walls,
not the model, decide where a real tip goes) follow, so that the navigator
still tries them; each retry starts somewhere else. No way in at all is the verdict OUT_OF_REACH, with its reason:
a graft that covers the branch, a turn beyond the bends' sum (and the
margin the branch's walls give), an ostium the straight tip cannot get
past, or no start within the stage's travel.

:func:`planning_query` asks the same for every target of a scene file and
every access it allows: the question a team asks before choosing the
access; :func:`recommended` picks, per target, the access to use.
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from catheter_navigation.access_path import AccessPath
from catheter_navigation.lumen import branch_coordinates, heading_error, wall_depths
from catheter_navigation.planning import access_words, covering_graft, local_tangent, ostium_foot, turn_verdict


class Strategy(enum.Enum):
    SLIDE_UP = 'slide_up'       # start under the ostium, advance up the wall
    FROM_ABOVE = 'from_above'   # start past the ostium, pull back down the wall


STRATEGY_WORDS = {Strategy.SLIDE_UP: 'sliding along the wall onto the ostium',
                  Strategy.FROM_ABOVE: 'pulled back along the wall onto the ostium from past it'}


@dataclass(frozen=True)
class Attempt:
    """One way in: the strategy, where it starts (m along the parent from the ostium centre: the distal
    segment's base under it for a slide, the straight tip over it for a pull-back) and the sum of the bends
    less the branch's turn (rad)."""
    strategy: Strategy
    start_offset: float
    extra_turn: float


@dataclass(frozen=True)
class OstiumGeometry:
    """A branch's ostium seen from its parent's centreline (the navigator's geometry, along the curve)."""
    foot: float               # m: arc length along the parent's centreline of the ostium centre
    height: float             # m the stage advances from insertion 0 to bring a point level with the ostium
    outward: np.ndarray       # unit: from the parent's centreline towards the branch, across its lumen there


def stage_height(vessel_map, parent, s):
    """m the stage advances from insertion 0 to bring the catheter level with arc length ``s`` of the
    centreline ``parent``: arc length from where the stage's origin lies along it, the way the catheter
    advances (up the centreline from the groin, down it from above)."""
    (origin,), _ = parent.project(np.zeros(3))
    return float(origin - s) if vessel_map.access_from_above else float(s - origin)


def ostium_geometry(vessel_map, branch):
    """The OstiumGeometry of ``branch`` in ``vessel_map`` (a Scene in its access's catheter_base)."""
    parent = {v.name: v for v in vessel_map.vessels}[branch.parent].centreline
    foot, outward = ostium_foot(vessel_map, branch)
    return OstiumGeometry(foot, stage_height(vessel_map, parent, foot), outward)


def start_insertion(model, ostium, attempt):
    """Stage position (m) where ``attempt`` starts at the ostium ``ostium`` (OstiumGeometry): the distal
    segment's base ``start_offset`` under the ostium centre (slide up), or the straight tip that far over it
    (from above)."""
    if attempt.strategy is Strategy.FROM_ABOVE:
        return ostium.height + attempt.start_offset - float(np.sum(model.lengths))
    return ostium.height - attempt.start_offset - float(np.sum(model.lengths[:-1]))


def attempt_turns(model, branch, attempt):
    """(proximal bend, distal bend) rad of ``attempt`` into ``branch``: the sum about the branch's turn."""
    limits = model.max_bend
    distal = min(float(limits[-1]), branch.turn)
    proximal = float(np.clip(branch.turn + attempt.extra_turn - distal, 0.0, limits[0]))
    return proximal, distal


@dataclass(frozen=True)
class Prediction:
    """What the kinematic model on the access path predicts of one way in."""
    enters: bool              # the tip's sweep meets the ostium and the turn puts it in the branch
    miss: float               # m: the sweep's closest approach to the ostium's mouth (0: it meets it)
    contact: float            # m: the deepest the predicted backbone lies past a wall on the way
    time: float               # s the way in takes at the settings' rates (from its start)
    # (N, 3) m: the tip's predicted places along the sweep, on the wall (what the navigator tracks)
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False, repr=False)
    stages: np.ndarray = field(default_factory=lambda: np.zeros(0), compare=False, repr=False)  # m, per point

    def expected_tip(self, insertion):
        """(3,) m: the predicted tip at the stage ``insertion``, or None off the sweep."""
        if len(self.stages) < 2:
            return None
        low, high = sorted((self.stages[0], self.stages[-1]))
        if not low <= insertion <= high:
            return None
        order = np.argsort(self.stages)
        return np.array([np.interp(insertion, self.stages[order], self.path[order, k]) for k in range(3)])


@dataclass(frozen=True)
class Plan:
    """The planner's answer for one target on one access."""
    target: str
    access: str                       # the access's name ('' for none)
    from_above: bool
    attempts: tuple = ()              # the ways in (Attempt), best first; () is no plan: OUT_OF_REACH
    predictions: tuple = ()           # a Prediction per attempt
    reason: str = ''                  # why there is no plan ('' with one)
    predicted_max_force: float = math.nan   # N: the first way in's predicted largest wall force
    predicted_time: float = math.nan        # s: the goal's predicted time (the first way in)

    @property
    def reachable(self):
        return bool(self.attempts)

    @property
    def way_in(self):
        """'from above (the aorta access), sliding along the wall onto the ostium', or '' without a plan."""
        if not self.attempts:
            return ''
        how = STRATEGY_WORDS[self.attempts[0].strategy]
        return f"{'from above' if self.from_above else 'from the groin'} (the {self.access or 'no'} access), {how}"


# the grid the planner searches: per strategy, the starts (m from the ostium centre) and extra turns (rad)
SEARCH_STARTS = {Strategy.SLIDE_UP: (0.060, 0.070, 0.085), Strategy.FROM_ABOVE: (0.010, 0.015, 0.025)}
SEARCH_EXTRA_TURNS = (math.radians(5.0), math.radians(12.0), math.radians(-5.0))
PREDICTION_STEP = 0.002       # m of stage between the predicted poses of a sweep
TURN_SLACK = math.radians(30.0)   # rad the turn's predicted heading may miss by: the branch's walls turn the rest
WALL_STIFFNESS = 60.0         # N/m: predicted force per m of the backbone past a wall (a guessed scale: design.md)


def search_grid():
    """Every way in the planner weighs: each strategy's starts, each with every extra turn."""
    return tuple(Attempt(strategy, start, extra) for strategy in (Strategy.SLIDE_UP, Strategy.FROM_ABOVE)
                 for start in SEARCH_STARTS[strategy] for extra in SEARCH_EXTRA_TURNS)


class _PredictiveModel:
    """The kinematic model with its base on the access path (or on catheter_base +z without an access)."""

    def __init__(self, model, scene, shaft_length=0.15):
        self.model, self.scene = model, scene
        self.path = AccessPath(scene, shaft_length) if scene.access else None

    def base(self, insertion):
        if self.path is None:
            return np.array([0.0, 0.0, insertion]), np.eye(3)
        return self.path.point(insertion), self.path.frame_at(insertion)

    def backbone(self, q, insertion, points_per_segment=5):
        position, frame = self.base(insertion)
        return position + self.model.backbone_points(q, points_per_segment) @ frame.T

    def tip(self, q, insertion):
        position, frame = self.base(insertion)
        pose = self.model.tip_pose(q)
        return position + frame @ pose[:3, 3], frame @ pose[:3, 2]

    def azimuth(self, insertion, outward):
        """The azimuth (rad, about the bending section's base z) of the world direction ``outward``."""
        _, frame = self.base(insertion)
        local = frame.T @ outward
        return math.atan2(local[1], local[0])


def predict(predictive, branch, ostium, attempt, settings, sweeps=None):
    """The Prediction of ``attempt`` into ``branch`` (OstiumGeometry ``ostium``) on ``predictive``;
    ``sweeps``: a dict that keeps each (strategy, start)'s sweep for the attempts that share it."""
    model, scene = predictive.model, predictive.scene
    start = start_insertion(model, ostium, attempt)
    upwards = attempt.strategy is Strategy.SLIDE_UP
    proximal, distal = attempt_turns(model, branch, attempt)
    key = (attempt.strategy, start, distal)
    sweeps = {} if sweeps is None else sweeps
    if key not in sweeps:
        sweeps[key] = _sweep(predictive, branch, ostium, start, upwards, distal, settings)
    contact, miss, met_at, travel, path, stages = sweeps[key]
    enters = False
    if met_at is not None:
        stage, lean, azimuth = met_at
        q = model.bend_towards(np.array([min(lean + proximal, float(model.max_bend[0])), distal]), azimuth)
        tip, heading = predictive.tip(q, stage)
        s, _ = branch_coordinates(branch, tip)
        enters = heading_error(heading, local_tangent(branch, s)) <= scene.heading_tolerance + TURN_SLACK
        contact = max(contact, float(np.max(wall_depths(scene, predictive.backbone(q, stage)[:-1]))))
    # the phases' durations at the settings' rates: to the start, the sweep, the turn, the advance, the dwell
    turn_time = (proximal + distal) / settings.max_bend_rate
    time = (abs(start) / settings.max_insertion_rate + turn_time
            + travel / (settings.max_insertion_rate if upwards else settings.pull_back_rate)
            + settings.depth / settings.max_insertion_rate + settings.dwell_time)
    return Prediction(enters, float(miss if math.isfinite(miss) else 1.0), contact, time, path, stages)


def _sweep(predictive, branch, ostium, start, upwards, distal, settings):
    """The slide's (or pull-back's) predicted sweep from ``start``: (the deepest contact m, the closest miss
    of the ostium's mouth m, (stage, lean, azimuth) where the tip meets the mouth or None, stage travel m,
    the predicted tip places (N, 3) m and their stages (N,) m)."""
    model, scene = predictive.model, predictive.scene
    mouth, mouth_radius = branch.point(branch.ostium), branch.radius
    sweep = np.arange(0.0, settings.slide_travel + 1e-9, PREDICTION_STEP)
    stages = start + (sweep if upwards else -sweep)
    stages = stages[(stages >= scene.insertion_limits[0] - 1e-9) & (stages <= scene.insertion_limits[1] + 1e-9)]
    parent = {v.name: v for v in scene.vessels}[branch.parent].centreline
    contact, miss, tips = 0.0, math.inf, []
    for stage in stages:
        azimuth = predictive.azimuth(stage, ostium.outward)
        lean, pressed = _lean_onto_wall(predictive, parent, ostium, stage, distal, azimuth, settings)
        q = model.bend_towards(np.array([lean, distal]), azimuth)
        points = predictive.backbone(q, stage)
        # the tip rides on the wall: the free tip beyond it is pressed back onto it by ``pressed``
        contact = max(contact, pressed, float(np.max(wall_depths(scene, points[:-2]))))
        tip = _onto_the_wall(parent, points[-1], ostium.outward, settings.wall_offset)
        tips.append(tip)
        gap = max(0.0, float(np.linalg.norm(tip - mouth)) - mouth_radius)
        miss = min(miss, gap)
        if gap <= settings.wall_offset + settings.lean_tolerance:
            return contact, miss, (stage, lean, azimuth), abs(stage - start), np.array(tips), stages[:len(tips)]
    return (contact, miss, None, abs(stages[-1] - start) if len(stages) else 0.0, np.array(tips).reshape(-1, 3),
            stages[:len(tips)])


def _across(parent, point, outward):
    """(m across the lumen towards ``outward`` from ``parent``'s centreline at ``point``'s foot, the lumen's
    radius there, the foot's point)."""
    (s,), _ = parent.project(point)
    foot = parent.at(s)
    return float(np.dot(point - foot, outward)), float(parent.radius_at(np.clip(s, 0.0, parent.length))), foot


def _onto_the_wall(parent, tip, outward, offset):
    """``tip`` moved back across the lumen (along ``outward``) onto the wall ``offset`` inside it, if beyond."""
    across, radius, _ = _across(parent, tip, outward)
    beyond = across - (radius - offset)
    return tip - beyond * outward if beyond > 0.0 else tip


def _lean_onto_wall(predictive, parent, ostium, stage, distal, azimuth, settings):
    """(rad of proximal bend towards ``azimuth`` that puts the tip on ``parent``'s wall at the branch's
    azimuth at ``stage``, m the free tip lies beyond that wall with it: the wall presses it back): a
    bisection on the tip's place across the lumen (the AIM phase's goal)."""
    model = predictive.model
    low, high = 0.0, float(model.max_bend[0])

    def beyond(lean):
        tip, _ = predictive.tip(model.bend_towards(np.array([lean, distal]), azimuth), stage)
        across, radius, _ = _across(parent, tip, ostium.outward)
        return across - (radius - settings.wall_offset)

    first = beyond(low)
    if first >= 0.0:
        return low, first
    if beyond(high) <= 0.0:
        return high, 0.0
    for _ in range(12):
        middle = 0.5 * (low + high)
        if beyond(middle) < 0.0:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high), 0.0


def reach_verdict(model, scene, branch, ostium, settings):
    """Why ``branch`` is out of reach on ``scene``'s access, in words; '' when it may be in reach."""
    graft, hole = covering_graft(scene, branch)
    if graft is not None and hole is None:
        return f'it is behind the graft {graft.name}, which has no fenestration for it'
    if not settings.reach_check:
        return ''
    too_far = turn_verdict(scene, branch, float(np.sum(model.max_bend)), settings.turn_margin,
                           ' (the walls turn the tip the rest)')
    if too_far:
        return too_far
    limits = scene.insertion_limits
    highest_tip = limits[1] + float(np.sum(model.lengths))   # the straight tip at the stage's far end
    if highest_tip < ostium.height + settings.entry_margin:
        return (f"the stage's travel ends with the straight tip {(ostium.height - highest_tip) * 1e3:.0f} mm "
                f'short of the ostium {access_words(scene)} (insertion_limits {list(limits)})')
    return ''


def plan_approach(model, scene, branch, settings, ostium=None, predictive=None):
    """The Plan into ``branch`` of ``scene`` (in its access's catheter_base) for the CannulationSettings
    ``settings``: ``settings.planner`` false keeps the reactive entry's own order (``settings.attempts``, no
    prediction); ``settings.reach_check`` false (the evaluation's control attempt) gives every way in the
    stage reaches and no verdict but a covering graft's."""
    ostium = ostium or ostium_geometry(scene, branch)
    plan = Plan(branch.name, scene.access, bool(scene.access_from_above))
    why = reach_verdict(model, scene, branch, ostium, settings)
    if why:
        return _no_plan(plan, why)
    limits = scene.insertion_limits
    low, high = limits[0] - settings.insertion_tolerance, limits[1] + settings.insertion_tolerance
    candidates = settings.attempts if not settings.planner else search_grid()
    feasible = [a for a in candidates if low <= start_insertion(model, ostium, a) <= high]
    if not feasible:
        return _no_plan(plan, f"no way in starts within the stage's travel {access_words(scene)} (insertion_limits "
                              f'{list(limits)}; the ostium is {ostium.height * 1e3:.0f} mm along its parent from '
                              'the stage)')
    predictive = predictive or _PredictiveModel(model, scene)
    sweeps = {}
    predictions = [predict(predictive, branch, ostium, a, settings, sweeps) for a in feasible]
    ranked = list(zip(feasible, predictions))
    if settings.planner:
        # predicted to enter first; then the reactive entry's own order (proven on the physics), then the
        # grid's: the model's contact depths are too coarse to rank by (the walls shape the real catheter)
        prior = {a: k for k, a in enumerate(tuple(settings.attempts) + search_grid())}
        ranked.sort(key=lambda pair: (not pair[1].enters, prior[pair[0]]))
        ranked = _varied(ranked)
    if settings.reach_check:
        ranked = ranked[:settings.max_attempts]
    attempts, predictions = zip(*ranked)
    first = predictions[0]
    return Plan(plan.target, plan.access, plan.from_above, tuple(attempts), tuple(predictions), '',
                WALL_STIFFNESS * first.contact, first.time)


def _varied(ranked):
    """``ranked`` (attempt, prediction) pairs reordered so that each retry starts somewhere else: the best of
    every (strategy, start) first, in rank order, then the rest; a retry from the same start with another
    turn meets the wall the same way."""
    seen, first, rest = set(), [], []
    for pair in ranked:
        where = (pair[0].strategy, pair[0].start_offset)
        (rest if where in seen else first).append(pair)
        seen.add(where)
    return first + rest


def _no_plan(plan, why):
    return Plan(plan.target, plan.access, plan.from_above, reason=f'{plan.target} is out of reach: {why}')


def planning_query(model, scene_file, settings, targets=None):
    """Plans for every target of the scene file ``scene_file`` (a bundled name or a path; or a scene dict)
    from every access it allows, target by target in the file's order: a list of Plan."""
    from catheter_navigation.vessel_map import load_scene, scene_from_dict
    build = (lambda access: scene_from_dict(scene_file, access)) if isinstance(scene_file, dict) else (
        lambda access: load_scene(scene_file, access))
    first = build(None)
    accesses = [a.name for a in first.accesses] or ['']
    plans = []
    for access in accesses:
        scene = first if access in ('', first.access) else build(access)
        predictive = _PredictiveModel(model, scene)
        for branch in scene.branches:
            if branch.target and (not targets or branch.name in targets):
                plans.append(plan_approach(model, scene, branch, settings, predictive=predictive))
    order = {b.name: i for i, b in enumerate(first.branches)}
    return sorted(plans, key=lambda p: order.get(p.target, 0))


def recommended(plans):
    """{target: the Plan to use}: per target, of its reachable plans the one predicted to enter with the
    least force, then the quickest; an unreachable target maps to its first plan (its reason)."""
    best = {}
    for plan in plans:
        key = (not plan.reachable, not (plan.predictions and plan.predictions[0].enters),
               plan.predicted_max_force if plan.reachable else 0.0, plan.predicted_time if plan.reachable else 0.0)
        if plan.target not in best or key < best[plan.target][0]:
            best[plan.target] = (key, plan)
    return {target: plan for target, (_, plan) in best.items()}
