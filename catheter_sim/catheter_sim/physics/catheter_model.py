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
  scene with an access vessel (``access.AccessPath``), on that vessel's axis
  pushing the passive shaft, a chain of links of the unprofiled body's
  stiffness with wall contact, through which the bending section enters;
- the scene's walls (``walls.py``) as static geoms of the world.

Frame: MuJoCo's world is ``catheter_base``. Links are not rotated in the
straight pose against the stage (turned back by the access path's bend, if
any), so a link's x and y are the base's once the shaft has made that bend,
as ``catheter_tip``'s are.
"""

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from catheter_sim.physics.walls import walls_mjcf

# Catheter links touch walls, never each other; walls touch links only.
CATHETER_CONTACT = 'contype="1" conaffinity="0"'
WALL_CONTACT = 'contype="0" conaffinity="1"'


@dataclass(frozen=True)
class TendonRoute:
    name: str           # 'rack_1_a': actuator name, then a (at psi) or b (at psi + pi)
    actuator: int       # index into the robot's actuators
    sign: float         # +1: a positive rack displacement pulls this tendon; -1: lets it out
    angle: float        # rad, in the link frames (psi plus the offsets up to its segment)
    end: float          # m along the chain where it is anchored (its segment's tip)


@dataclass
class PhysicsModel:
    """A compiled model and where things are in it."""

    model: mujoco.MjModel
    shape_model: mujoco.MjModel  # the same catheter without walls (tendon lengths of a pose)
    xml: str
    routes: list            # TendonRoute, in MuJoCo tendon and actuator order
    link_bodies: np.ndarray  # body ids, stage to tip: the shaft's (with an access path), then the bending links
    link_geoms: np.ndarray   # geom ids of the links, same order
    shaft_arc: np.ndarray    # m along the chain from the stage of each shaft joint (none without an access path)
    joint_arc: np.ndarray    # m along the chain of each joint
    length: float            # m, the bending section
    stage_mocap: int         # mocap index of the stage
    tendon_stiffness: float  # N/m of the actuators
    wall_names: dict         # geom id -> wall name
    joint_segment: np.ndarray  # segment (0-based) of each joint
    joint_share: np.ndarray    # the share of its segment's bend each joint takes (1 / links)
    segment_frames: np.ndarray  # rad: each segment's frame about z from the links' (the offsets summed)


def _links(robot, link_length):
    """(segment index, link length) per joint, base to tip: ceil(L / link_length) links per segment."""
    joints = []
    for k, segment in enumerate(robot.segments):
        count = max(1, math.ceil(segment.length / link_length - 1e-9))
        joints += [(k, segment.length / count)] * count
    return joints


def _fmt(values):
    return ' '.join(f'{float(v):.9g}' for v in values)


def build_physics_model(robot, properties, pieces=(), tendons='inextensible', link_length=None, access=None):
    """Compile the model; ``pieces`` are the scene's WallPieces (none: free space).

    ``access``: the scene's access.AccessPath (None: the stage on +z, the shaft straight and rigid).

    ``tendons``: 'inextensible' (the kinematics' transmission gains of 1) or
    'physical' (properties' tendon stiffness: the bend falls short).
    """
    if tendons not in ('inextensible', 'physical'):
        raise ValueError(f"tendons: expected 'inextensible' or 'physical', got {tendons!r}")
    p = properties
    link_length = link_length or p.link_length
    joints = _links(robot, link_length)
    starts = np.concatenate([[0.0], np.cumsum([s.length for s in robot.segments])])
    arcs = []
    for k in range(robot.n_segments):
        ks = [j for j, (seg, _) in enumerate(joints) if seg == k]
        length = joints[ks[0]][1]
        for m, j in enumerate(ks):
            arcs.append(starts[k] + (m + 0.5) * length)
    arcs = np.array(arcs)
    total = float(starts[-1])
    body_start = np.concatenate([[0.0], arcs])        # body b spans [body_start[b], body_end[b]]
    body_end = np.concatenate([arcs, [total]])
    cumulative = np.cumsum([s.offset for s in robot.segments])
    routes = []
    for i, act in enumerate(robot.actuators):
        base_angle = act.angle + cumulative[act.segment]
        for side, extra, sign in (('a', 0.0, 1.0), ('b', math.pi, -1.0)):
            routes.append(TendonRoute(f'{act.name}_{side}', i, sign * act.direction, base_angle + extra,
                                      float(starts[act.segment + 1])))
    radius = p.radius
    kp = p.tendon_stiffness if tendons == 'physical' else p.inextensible_stiffness
    contact = (f'condim="3" friction="{p.friction:g} 0.005 0.0001" solref="{_fmt(p.solref)}" '
               f'solimp="{_fmt(p.solimp)}"')

    def site_xml(route, b, z):
        arc = body_start[b] + z
        segment = int(np.searchsorted(starts, min(arc, total - 1e-12), side='right') - 1)
        r = robot.segments[segment].pitch_radius
        pos = _fmt([r * math.cos(route.angle), r * math.sin(route.angle), z])
        return f'<site name="{route.name}:{b}:{z:.6f}" pos="{pos}" size="0.0002"/>'

    # sites per body, and per tendon the ordered site names
    body_sites = {b: [] for b in range(len(body_start))}
    tendon_sites = {}
    delta = p.tendon_site_offset
    for route in routes:
        names = []

        def add(b, z):
            xml = site_xml(route, b, z)
            body_sites[b].append(xml)
            names.append(xml.split('"')[1])
        add(0, 0.0)
        for j, arc in enumerate(arcs):
            if arc >= route.end:
                break
            add(j, arc - delta - body_start[j])     # before the joint, on the body below it
            add(j + 1, delta)                         # after it, on the body above
        end_body = int(np.searchsorted(body_start, route.end - 1e-12, side='right') - 1)
        add(end_body, route.end - body_start[end_body])
        tendon_sites[route.name] = names

    lines = []

    def hinges(name, k):
        return [f'<joint name="{name}_{axis_name}" type="hinge" axis="{axis}" stiffness="{k:.9g}" '
                f'damping="{k * p.joint_damping_time:.9g}" armature="{p.joint_armature:.9g}"/>'
                for axis, axis_name in (('1 0 0', 'x'), ('0 1 0', 'y'))]

    def body_xml(b, indent, offset=0.0, first_joint=None):
        """Link b and the ones after it; link 0 at ``offset`` on its parent, hinged there if ``first_joint``."""
        pad = ' ' * indent
        length = body_end[b] - body_start[b]
        pos = offset if b == 0 else body_start[b] - body_start[b - 1]
        lines.append(f'{pad}<body name="link_{b}" pos="0 0 {pos:.9g}">')
        if b > 0:
            segment, link = joints[b - 1]
            lines.extend(f'{pad}  {j}' for j in hinges(f'bend_{b}', p.bending_stiffness(
                segment, robot.segments[segment].pitch_radius) / link))
        elif first_joint is not None:
            lines.extend(f'{pad}  {j}' for j in hinges('shaft_end', first_joint))
        lines.append(f'{pad}  <geom name="link_{b}" type="capsule" fromto="0 0 0 0 0 {length:.9g}" '
                     f'size="{radius:.9g}" density="{p.density:g}" {CATHETER_CONTACT} {contact}/>')
        lines.extend(f'{pad}  {s}' for s in body_sites[b])
        if b + 1 < len(body_start):
            body_xml(b + 1, indent + 2)
        lines.append(f'{pad}</body>')

    shaft_lines, shaft_arc, pad = [], np.zeros(0), 6
    if access is not None:
        count = max(1, math.ceil(p.shaft_length / p.shaft_link_length - 1e-9))
        shaft_link = p.shaft_length / count
        k = p.body_bending_stiffness(robot.segments[0].pitch_radius) / shaft_link
        shaft_arc = shaft_link * np.arange(1, count + 1)   # the last joint is the bending section's base
        for i in range(count):
            shaft_lines.append(f'{" " * pad}<body name="shaft_{i}" pos="0 0 {0.0 if i == 0 else shaft_link:.9g}">')
            if i > 0:
                shaft_lines.extend(f'{" " * pad}  {j}' for j in hinges(f'shaft_{i}', k))
            shaft_lines.append(f'{" " * pad}  <geom name="shaft_{i}" type="capsule" '
                               f'fromto="0 0 0 0 0 {shaft_link:.9g}" '
                               f'size="{radius:.9g}" density="{p.density:g}" {CATHETER_CONTACT} {contact}/>')
            pad += 2
        lines.extend(shaft_lines)
        body_offset, first_joint = shaft_link, k
    else:
        body_offset, first_joint = 0.0, None
    body_xml(0, pad, body_offset, first_joint)
    for i in reversed(range(len(shaft_arc))):   # close the shaft's bodies around the bending section
        lines.append(f'{" " * (6 + 2 * i)}</body>')
    walls = walls_mjcf(pieces, f'{WALL_CONTACT} {contact}') if pieces else ''
    tendon_xml = '\n'.join(
        f'    <spatial name="{route.name}" width="0.0001">'
        + ''.join(f'<site site="{s}"/>' for s in tendon_sites[route.name]) + '</spatial>'
        for route in routes)
    actuator_xml = '\n'.join(
        f'    <position name="{route.name}" tendon="{route.name}" kp="{kp:.9g}" kv="{kp * p.joint_damping_time:.9g}" '
        'forcelimited="true" '
        f'forcerange="{-p.max_tension:g} 0" ctrllimited="false"/>' for route in routes)
    rigid_shaft = '' if access is not None else (
        f'      <geom name="shaft" type="capsule" fromto="0 0 {-p.shaft_length:.9g} 0 0 0" size="{radius:.9g}" '
        'contype="0" conaffinity="0" mass="0.001"/>')
    # jacobian="sparse": MuJoCo's automatic choice is dense below 60 degrees of freedom, but a chain's
    # contact rows each touch only the joints behind one link: the constraint step costs 40 % less
    xml = f'''<mujoco model="catheter">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{p.timestep:g}" integrator="discrete" cone="elliptic" impratio="10" gravity="0 0 0"
          jacobian="sparse"/>
  <worldbody>
{{walls}}
    <body name="stage" mocap="true" pos="0 0 0">
{rigid_shaft}
{chr(10).join(lines)}
    </body>
  </worldbody>
  <tendon>
{tendon_xml}
  </tendon>
  <actuator>
{actuator_xml}
  </actuator>
</mujoco>
'''
    # The walls are geoms of the world body: static, never colliding with each other, and
    # (unlike a body of their own) sorted by MuJoCo's broadphase piece by piece: a quarter
    # of the collision cost with the aorta's 5000 pieces.
    shape_model = mujoco.MjModel.from_xml_string(xml.replace('{walls}', ''))
    xml = xml.replace('{walls}', walls)
    model = mujoco.MjModel.from_xml_string(xml)
    names = [f'shaft_{i}' for i in range(len(shaft_arc))] + [f'link_{b}' for b in range(len(body_start))]
    link_bodies = np.array([model.body(name).id for name in names])
    link_geoms = np.array([model.geom(name).id for name in names])
    wall_names = {}
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name.startswith('wall:'):
            wall_names[g] = name.split(':')[1]
    segments = np.array([seg for seg, _ in joints])
    counts = np.bincount(segments, minlength=robot.n_segments)
    return PhysicsModel(model, shape_model, xml, routes, link_bodies, link_geoms, shaft_arc, arcs, total,
                        int(model.body_mocapid[model.body('stage').id]), kp, wall_names, segments,
                        1.0 / counts[segments], cumulative.copy())
