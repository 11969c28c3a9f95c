"""The MuJoCo model of the catheter, built from the robot description; no rclpy.

The kinematics' robot description (segment lengths and offsets, tendon pitch
radii, the actuator map) and the physical properties (``physics.yaml``) give:

- a chain of rigid links on the insertion stage, a capsule each, joined by two
  orthogonal hinges (no torsion) at ``(m - 1/2)`` link lengths into each
  segment, so the half-links at the ends make the chain's compliance the
  segment's ``L / EI``; each hinge has the stiffness ``EI / l``;
- two spatial tendons per actuator (a pair at ``psi`` and ``psi + pi`` of its
  segment's frame), each through sites a short way either side of every joint
  it crosses, from the base to the tip of its segment: a distal tendon runs
  through the proximal segment, which is the coupled tendon map of the
  kinematics, here by geometry;
- one pull-only position actuator per tendon on its length: the rack pulls one
  tendon of its pair by its displacement and lets the other out as much, as
  the pinion between the two racks does;
- the insertion stage as a mocap body carrying the chain: along
  ``catheter_base`` +z with the passive shaft straight behind it; or, in a
  scene with an access (``catheter_navigation.access_path.AccessPath``), along the access path, turned
  with it, pushing the passive shaft, a chain of links of the unprofiled
  body's stiffness with wall contact, through which the bending section enters;
- the scene's walls (``walls.py``) as static geoms of the world.

The model is built with MuJoCo's model-editing API (``mujoco.MjSpec``), its
elements kept as they are made: their ids in the compiled model come from
them, not from names.

Frame: MuJoCo's world is ``catheter_base``. Links are not rotated in the
straight pose against the stage (turned back by the access path's bend, if
any), so a link's x and y are the base's once the shaft has made that bend,
as ``catheter_tip``'s are.
"""

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from catheter_sim.physics.walls import add_wall_geoms

# Catheter links touch walls, never each other; walls touch links only.
CATHETER_CONTACT = {'contype': 1, 'conaffinity': 0}
WALL_CONTACT = {'contype': 0, 'conaffinity': 1}
HINGE_AXES = (('x', (1.0, 0.0, 0.0)), ('y', (0.0, 1.0, 0.0)))
SITE_SIZE = 0.0002      # m, drawn only
TENDON_WIDTH = 0.0001   # m, drawn only
RIGID_SHAFT_MASS = 0.001  # kg: the straight shaft on the stage (no contact) only needs some mass


@dataclass(frozen=True)
class TendonRoute:
    name: str           # 'rack_1_a': actuator name, then a (at psi) or b (at psi + pi)
    actuator: int       # index into the robot's actuators
    sign: float         # +1: a positive rack displacement pulls this tendon; -1: lets it out
    angle: float        # rad, in the link frames (psi plus the offsets up to its segment)
    end: float          # m along the bending section where it is anchored (its segment's tip)


@dataclass(frozen=True)
class Chain:
    """Where the joints of the chain lie and what share of a segment's bend each takes."""

    shaft_arc: np.ndarray       # m from the stage of each shaft joint, the last the bending section's base
                                # (none without an access path)
    joint_arc: np.ndarray       # m from the bending section's base of each of its joints
    joint_segment: np.ndarray   # segment (0-based) of each joint
    joint_share: np.ndarray     # the share of its segment's bend each joint takes (1 / links)
    segment_frames: np.ndarray  # rad: each segment's frame about z from the links' (the offsets summed)
    length: float               # m, the bending section

    @property
    def link_starts(self):
        """m from the bending section's base where each of its links starts: the base, then every joint."""
        return np.concatenate([[0.0], self.joint_arc])


@dataclass(frozen=True)
class PhysicsModel:
    """A compiled model and where things are in it."""

    model: mujoco.MjModel
    shape_model: mujoco.MjModel  # the same catheter without walls (tendon lengths of a pose); the same body ids
    chain: Chain
    routes: tuple                # TendonRoute, in MuJoCo tendon and actuator order
    link_bodies: np.ndarray      # body ids, stage to tip: the shaft's (with an access path), then the bending links
    wall_names: dict             # geom id -> wall name

    @property
    def link_geoms(self):
        """Geom ids of the links, in ``link_bodies`` order (a link's capsule is its only geom)."""
        return self.model.body_geomadr[self.link_bodies]

    @property
    def stage_mocap(self):
        """Mocap index of the stage, which carries the first link."""
        return int(self.model.body_mocapid[self.model.body_parentid[self.link_bodies[0]]])

    @property
    def tendon_stiffness(self):
        """N/m of the tendons' actuators (their position gain)."""
        return float(self.model.actuator_gainprm[0, 0])


@dataclass(frozen=True)
class _Link:
    """One rigid link of the chain as it is built."""

    name: str
    length: float      # m
    hinge: str         # name of the hinge pair at its base; '' for one fixed to the stage
    stiffness: float   # N m/rad of each of its hinges


def _bending_joints(robot, link_length):
    """(segment index, link length) per joint, base to tip: ceil(L / link_length) links per segment."""
    joints = []
    for k, segment in enumerate(robot.segments):
        count = max(1, math.ceil(segment.length / link_length - 1e-9))
        joints += [(k, segment.length / count)] * count
    return joints


def _segment_starts(robot):
    """m from the bending section's base where each segment starts, then its tip."""
    return np.concatenate([[0.0], np.cumsum([s.length for s in robot.segments])])


def _shaft_arc(p):
    """m from the stage of each joint of the physical shaft: links of about ``shaft_link_length``, the
    last joint the bending section's base."""
    count = max(1, math.ceil(p.shaft_length / p.shaft_link_length - 1e-9))
    return p.shaft_length / count * np.arange(1, count + 1)


def _chain(robot, joints, shaft_arc):
    """The bending joints at ``(m + 1/2)`` link lengths into each segment, behind them the shaft's."""
    starts = _segment_starts(robot)
    arcs = []
    for k in range(robot.n_segments):
        links = [link for segment, link in joints if segment == k]
        arcs += [starts[k] + (m + 0.5) * link for m, link in enumerate(links)]
    segments = np.array([segment for segment, _ in joints])
    counts = np.bincount(segments, minlength=robot.n_segments)
    return Chain(shaft_arc, np.array(arcs), segments, 1.0 / counts[segments],
                 np.cumsum([s.offset for s in robot.segments]), float(starts[-1]))


def _tendon_routes(robot, chain):
    """A pair per actuator, at its ``psi`` and ``psi + pi`` turned into the links' frame."""
    starts = _segment_starts(robot)
    routes = []
    for i, act in enumerate(robot.actuators):
        base_angle = act.angle + chain.segment_frames[act.segment]
        for side, extra, sign in (('a', 0.0, 1.0), ('b', math.pi, -1.0)):
            routes.append(TendonRoute(f'{act.name}_{side}', i, sign * act.direction, base_angle + extra,
                                      float(starts[act.segment + 1])))
    return tuple(routes)


def _links(robot, p, chain, joints):
    """The chain's links from the stage: the shaft's (with an access path), then the bending section's."""
    links = []
    if len(chain.shaft_arc):
        shaft_link = chain.shaft_arc[0]   # the first shaft joint is one link from the stage
        k = p.body_bending_stiffness(robot.segments[0].pitch_radius) / shaft_link
        links = [_Link(f'shaft_{i}', shaft_link, f'shaft_{i}' if i else '', k) for i in range(len(chain.shaft_arc))]
    starts = chain.link_starts
    ends = np.concatenate([chain.joint_arc, [chain.length]])
    for b in range(len(starts)):
        if b > 0:
            segment, link = joints[b - 1]
            hinge, k = f'bend_{b}', p.bending_stiffness(segment, robot.segments[segment].pitch_radius) / link
        else:   # the bending section's base: hinged to the shaft's end, or fixed to the stage
            hinge, k = ('shaft_end', links[-1].stiffness) if links else ('', 0.0)
        links.append(_Link(f'link_{b}', ends[b] - starts[b], hinge, k))
    return links


def _new_spec(p):
    spec = mujoco.MjSpec()
    spec.modelname = 'catheter'
    spec.option.timestep = p.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.gravity = (0.0, 0.0, 0.0)
    # sparse: MuJoCo's automatic choice is dense below 60 degrees of freedom, but a chain's contact
    # rows each touch only the joints behind one link: the constraint step costs 40 % less
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE
    # sleep enabled, the catheter never asleep (_add_chain): MuJoCo then poses the static wall geoms
    # once instead of at every step (11 ns a piece: 0.1 ms a step with 9000 pieces)
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    return spec


def _add_chain(stage, links, p, contact):
    """The links as nested bodies on the stage, each at its predecessor's end; their bodies, stage to tip."""
    bodies, parent, offset = [], stage, 0.0
    for link in links:
        body = parent.add_body(name=link.name, pos=(0.0, 0.0, offset))
        if link.hinge and not any(b.sleep == mujoco.mjtSleepPolicy.mjSLEEP_NEVER for b in bodies):
            body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER   # the chain's movable root: never asleep
        if link.hinge:
            for axis_name, axis in HINGE_AXES:
                body.add_joint(name=f'{link.hinge}_{axis_name}', type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                               stiffness=link.stiffness, damping=link.stiffness * p.joint_damping_time,
                               armature=p.joint_armature)
        body.add_geom(name=link.name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=(0, 0, 0, 0, 0, link.length),
                      size=(p.radius, 0, 0), density=p.density, **CATHETER_CONTACT, **contact)
        bodies.append(body)
        parent, offset = body, link.length
    return bodies


def _site_stations(route, chain, offset):
    """(bending link, m along it) of each site a route's tendon runs through: ``offset`` either side of
    every joint it crosses, from the bending section's base to its end."""
    body_start = chain.link_starts
    stations = [(0, 0.0)]
    for j, arc in enumerate(chain.joint_arc):
        if arc >= route.end:
            break
        stations += [(j, arc - offset - body_start[j]),   # before the joint, on the body below it
                     (j + 1, offset)]                      # after it, on the body above
    end_body = int(np.searchsorted(body_start, route.end - 1e-12, side='right') - 1)
    return stations + [(end_body, route.end - body_start[end_body])]


def _add_tendons(spec, robot, p, chain, routes, bending_bodies, kp):
    """Per route a spatial tendon through its sites, and the position actuator on its length."""
    starts, link_starts = _segment_starts(robot), chain.link_starts
    for route in routes:
        tendon = spec.add_tendon(name=route.name, width=TENDON_WIDTH)
        for b, z in _site_stations(route, chain, p.tendon_site_offset):
            arc = link_starts[b] + z
            segment = int(np.searchsorted(starts, min(arc, chain.length - 1e-12), side='right') - 1)
            r = robot.segments[segment].pitch_radius
            site = bending_bodies[b].add_site(name=f'{route.name}:{b}:{z:.6f}',
                                              pos=(r * math.cos(route.angle), r * math.sin(route.angle), z))
            site.size[0] = SITE_SIZE   # a sphere: its radius only
            tendon.wrap_site(site.name)
        actuator = spec.add_actuator(name=route.name, trntype=mujoco.mjtTrn.mjTRN_TENDON, target=route.name,
                                     forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                     forcerange=(-p.max_tension, 0.0), ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE)
        actuator.set_to_position(kp=kp, kv=kp * p.joint_damping_time)


def build_physics_model(robot, properties, pieces=(), tendons='inextensible', link_length=None, access=None):
    """Compile the model; ``pieces`` are the scene's WallPieces (none: free space).

    ``access``: the scene's access_path.AccessPath (None: the stage on +z, the shaft straight and rigid).

    ``tendons``: 'inextensible' (the kinematics' transmission gains of 1) or
    'physical' (properties' tendon stiffness: the bend falls short).
    """
    if tendons not in ('inextensible', 'physical'):
        raise ValueError(f"tendons: expected 'inextensible' or 'physical', got {tendons!r}")
    p = properties
    joints = _bending_joints(robot, link_length or p.link_length)
    chain = _chain(robot, joints, _shaft_arc(p) if access is not None else np.zeros(0))
    routes = _tendon_routes(robot, chain)
    spec = _new_spec(p)
    # physics.yaml gives solimp's first three (dmin, dmax, width); its midpoint and power stay MuJoCo's
    solimp = np.concatenate([p.solimp, spec.default.geom.solimp[len(p.solimp):]])
    contact = {'condim': 3, 'friction': (p.friction, 0.005, 0.0001), 'solref': p.solref, 'solimp': solimp}
    stage = spec.worldbody.add_body(name='stage', mocap=True)
    if access is None:
        stage.add_geom(name='shaft', type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=(0, 0, -p.shaft_length, 0, 0, 0),
                       size=(p.radius, 0, 0), contype=0, conaffinity=0, mass=RIGID_SHAFT_MASS)
    bodies = _add_chain(stage, _links(robot, p, chain, joints), p, contact)
    _add_tendons(spec, robot, p, chain, routes, bodies[len(chain.shaft_arc):],
                 p.tendon_stiffness if tendons == 'physical' else p.inextensible_stiffness)
    shape_model = spec.compile()
    # The walls are geoms of the world body: static, never colliding with each other, and
    # (unlike a body of their own) sorted by MuJoCo's broadphase piece by piece: a quarter
    # of the collision cost with the aorta's 5000 pieces.
    walls = add_wall_geoms(spec.worldbody, pieces, **WALL_CONTACT, **contact)
    model = spec.compile()
    return PhysicsModel(model, shape_model, chain, routes, np.array([body.id for body in bodies]),
                        {wall.id: piece.wall for wall, piece in zip(walls, pieces)})
