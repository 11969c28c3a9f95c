"""Cost of the physical catheter (sim_node's mujoco backend), per scene: prints numbers; not a test.

    .venv/bin/python -m bench.bench_physics [--quick] [--scene NAME_OR_FILE ...] [--json FILE]

For 12 and 24 links (10 and 5 mm), in free space and in each scene's walls
(the bundled scenes with vessels: aorta, and aaa / aaa_fevar where
catheter_navigation's config has them, or the ``--scene`` files), each
entered by its default access (up its left iliac):

1. in-process: the physics alone, driven by a fixed wall-riding session (pull
   back, the distal bend towards base +x, up the wall, the proximal bend, on:
   in the aorta the entry into a left renal artery at 100 mm from a straight
   base; from the iliac it rides the wall in contact the whole way): the CPU
   per MuJoCo step, the real-time factor (physics s per s of the thread's CPU
   and of the wall clock), the contacts per step;
2. sim_node as a process at 100 Hz following the same session's rack
   commands from the bench's node: its CPU (share of one core) and the
   real-time factor it reports in its diagnostics (median and lowest);
3. sim_node's start-up work on every bundled scene (rings too) and every
   access it allows: building the walls (``wall_pieces``) and checking them
   for gaps (``check_walls``), s of CPU each, and the pieces.
"""

import argparse
import dataclasses
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from bench.bench_graph import cpu_mark, cpu_since, emit_results
from catheter_common.discovery import apply_discovery_default
from catheter_common.qos import COMMAND_QOS, DIAGNOSTICS_QOS
from catheter_harness.observer import PrivateNode
from catheter_harness.processes import ProcessGroup
from catheter_kinematics.robot import default as default_robot
from catheter_navigation.vessel_map import load_scene, scene_path
from catheter_sim.physics.properties import load_properties, physics_path
from catheter_navigation.access_path import AccessPath
from catheter_sim.physics.simulation import PhysicalCatheter
from catheter_sim.physics.walls import WallSettings, check_walls, wall_pieces

DOMAIN_ID = 97
LINK_LENGTHS = {12: 0.01, 24: 0.005}     # links -> m
BUNDLED_SCENES = ('aorta', 'rings', 'aaa', 'aaa_fevar')   # those catheter_navigation's config has
STEP = 0.01                               # s per call, sim_node's 100 Hz


def renal_session(kinematics):
    """(racks m, insertion m) every STEP s: the wall-riding session (see the module's docstring)."""
    def towards_x(theta_1, theta_2):
        return kinematics.bend_towards([theta_1, theta_2], 0.0)
    plan = [(towards_x(0.0, 0.0), -0.035, 3.5), (towards_x(0.0, 0.628), -0.035, 1.5),
            (towards_x(0.0, 0.628), 0.06, 9.5), (towards_x(0.66, 0.628), 0.06, 1.5),
            (towards_x(0.66, 0.628), 0.08, 2.0)]
    q, insertion, samples = np.zeros(4), 0.0, []
    for goal, insertion_goal, seconds in plan:
        for _ in range(int(round(seconds / STEP))):
            q = q + np.clip(goal - q, -0.5 * STEP, 0.5 * STEP)
            insertion += float(np.clip(insertion_goal - insertion, -0.01 * STEP, 0.01 * STEP))
            samples.append((kinematics.racks_from_configuration(q), insertion))
    return samples


def bundled_scenes():
    """The bundled scenes catheter_navigation's config has (aaa and aaa_fevar come with the anatomy families)."""
    found = []
    for name in BUNDLED_SCENES:
        if scene_path(name).is_file():
            found.append(name)
    return found


def shaft_for(scene, properties):
    """``properties`` with a shaft long enough for the scene's highest insertion (in 10 mm steps, as
    make eval lengthens it; sim_node refuses a scene its shaft is too short for)."""
    if scene is None or not scene.access:
        return properties
    while AccessPath(scene, properties.shaft_length).highest_insertion() < scene.insertion_limits[1]:
        properties = dataclasses.replace(properties, shaft_length=round(properties.shaft_length + 0.01, 6))
    return properties


def in_process(links, scene_name, quick):
    robot, scene = default_robot(), load_scene(scene_name) if scene_name else None
    properties = shaft_for(scene, load_properties(robot.n_segments))
    catheter = PhysicalCatheter(robot, properties, scene, link_length=LINK_LENGTHS[links])
    session = renal_session(catheter.kinematics)
    if quick:
        session = session[:len(session) // 2]
    contacts = 0
    cpu, wall = time.thread_time(), time.perf_counter()
    for racks, insertion in session:
        contacts += len(catheter.step(racks, insertion, STEP).contacts)
    cpu, wall = time.thread_time() - cpu, time.perf_counter() - wall
    physics = len(session) * STEP
    steps = physics / catheter.properties.timestep
    return {'links': catheter.n_links, 'walls': len(catheter.pieces), 'shaft_m': properties.shaft_length,
            'physics_s': physics,
            'step_cpu_us': cpu / steps * 1e6, 'rtf_cpu': physics / cpu, 'rtf_wall': physics / wall,
            'contacts_per_step': contacts / len(session), 'recovered': catheter.engine.recoveries}


def as_process(group, links, scene_name, quick, folder):
    """sim_node at 100 Hz following the renal session's racks; its CPU and reported real-time factors.

    A scene whose highest insertion the bundled shaft falls short of gets a physics file (in ``folder``)
    with the shaft ``shaft_for`` gives it."""
    params = {'backend': 'mujoco', 'scene': scene_name, 'link_length': LINK_LENGTHS[links],
              'insertion_joint': 'insertion', 'insertion_limits': [-0.05, 0.20], 'max_speed': 0.002}
    bundled = load_properties(2)
    shaft = shaft_for(load_scene(scene_name) if scene_name else None, bundled).shaft_length
    if shaft != bundled.shaft_length:
        data = yaml.safe_load(physics_path().read_text())
        data['shaft']['length'] = shaft
        params['physics_file'] = str(Path(folder) / f'physics-shaft-{shaft:.2f}.yaml')
        Path(params['physics_file']).write_text(yaml.safe_dump(data))
    process = group.start('sim_node', params=params, name=f'sim_node-{links}-{Path(scene_name or "free").stem}')
    node = PrivateNode('bench_physics', group.domain_id, group)
    try:
        states, factors = [], []
        node.node.create_subscription(JointState, 'joint_states', states.append, 10)
        node.node.create_subscription(DiagnosticArray, 'diagnostics', lambda m: factors.extend(
            float(v.value) for s in m.status if s.name.endswith('physics') for v in s.values
            if v.key == 'real_time_factor'), DIAGNOSTICS_QOS)
        commands = node.node.create_publisher(JointState, 'rack_command', COMMAND_QOS)
        node.wait_until(lambda: states and commands.get_subscription_count() > 0, 120.0, 'sim_node')
        robot = default_robot()
        session = renal_session(PhysicalCatheter(robot, load_properties(2)).kinematics)
        session = session[:len(session) // 2] if quick else session
        names = [a.name for a in robot.actuators] + ['insertion']
        mark = cpu_mark({'sim_node': process})
        start = time.monotonic()
        for i, (racks, insertion) in enumerate(session):
            commands.publish(JointState(name=names, position=[*map(float, racks), insertion]))
            node.spin_for(max(0.0, start + (i + 1) * STEP - time.monotonic()))
        cpu, seconds = cpu_since(mark, {'sim_node': process})
        node.spin_for(1.5)   # one more diagnostics period
        finite = [f for f in factors if math.isfinite(f)]
        return {'cpu': cpu['sim_node'], 'seconds': seconds,
                'reported_rtf': float(np.median(finite)) if finite else math.nan,
                'lowest_rtf': float(np.min(finite)) if finite else math.nan}
    finally:
        node.close()
        group.stop(process)


def wall_checks(names=None):
    """Per bundled scene and access: CPU s building its walls and checking them for gaps (sim_node's start)."""
    properties = load_properties(default_robot().n_segments)
    settings = WallSettings(thickness=properties.wall_thickness)
    out = {}
    for name in names or bundled_scenes():
        for access in [a.name for a in load_scene(name).accesses] or [None]:
            scene = load_scene(name, access)
            started = time.process_time()
            pieces = wall_pieces(scene, settings)
            built = time.process_time()
            check_walls(scene, pieces, properties.outer_diameter, settings)
            key = f'{Path(name).stem}' + (f' ({access})' if access else '')
            out[key] = {'pieces': len(pieces), 'build_cpu_s': built - started,
                        'check_cpu_s': time.process_time() - built}
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='the first half of each session')
    parser.add_argument('--scene', action='append', help='a scene (bundled name or YAML file) to run instead of '
                        'the bundled ones; may be given more than once')
    parser.add_argument('--links', type=int, choices=sorted(LINK_LENGTHS), action='append',
                        help='only these link counts (default: all)')
    parser.add_argument('--no-process', action='store_true', help='the in-process runs only (no sim_node)')
    parser.add_argument('--json', help='write the results to this file')
    parser.add_argument('--domain-id', type=int, default=DOMAIN_ID)
    args = parser.parse_args(argv)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    apply_discovery_default()
    scenes = args.scene or [n for n in bundled_scenes() if load_scene(n).vessels]
    results = {'load_before': os.getloadavg(), 'runs': [], 'wall_check_cpu_s': wall_checks(args.scene)}
    print(f"walls at start, CPU s: {json.dumps(results['wall_check_cpu_s'])}", flush=True)
    with tempfile.TemporaryDirectory(prefix='bench_physics-') as tmp:
        group = ProcessGroup(args.domain_id, Path(tmp))
        try:
            for links in args.links or LINK_LENGTHS:
                for scene_name in ['', *scenes]:
                    print(f'physics, {links} links, {scene_name or "free space"}', flush=True)
                    run = {'walls_scene': scene_name, **in_process(links, scene_name, args.quick)}
                    if not args.no_process:
                        run['sim_node'] = as_process(group, links, scene_name, args.quick, tmp)
                    print('  ' + json.dumps(run), flush=True)
                    results['runs'].append(run)
        finally:
            group.close()
    return emit_results(results, args.json)


if __name__ == '__main__':
    raise SystemExit(main())
