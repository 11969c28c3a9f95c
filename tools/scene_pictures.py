#!/usr/bin/env python3
"""Pictures of a scene as the console and the demo's figure draw it: the docs' curved-scene images.

    .venv/bin/python tools/scene_pictures.py SCENE [--access A] [--target left_renal] [--console OUT.png]
        [--figure OUT.png]

Runs catheter_console alone on ``SCENE`` (a bundled name or a YAML file) in a
ROS domain of its own, publishes a catheter_state whose model shape heads for
``--target``'s ostium (the best of a grid of bends and insertions), takes the
page's header and views with headless Chromium, and writes the demo's figure of a session that
bends there (catheter_bringup.figure). No handle, no physics.
"""

import argparse
import io
import itertools
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from catheter_bringup.figure import save_figure
from catheter_harness.browser import Browser
from catheter_harness.domains import hold_domain
from catheter_harness.waiting import wait_until
from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default as default_robot
from catheter_navigation.vessel_map import load_scene

ROOT = Path(__file__).resolve().parent.parent


def pose_towards(model, scene, target):
    """(q, insertion) of the grid's model shape whose tip is nearest a point 3 mm into ``target``."""
    branch = next(b for b in scene.branches if b.name == target)
    goal = branch.point(branch.ostium + 0.003)
    low, high = scene.insertion_limits
    best = None
    for u1, u2, insertion in itertools.product(np.linspace(0.0, 1.2, 13), np.linspace(-0.6, 1.2, 19),
                                               np.linspace(max(low, 0.0), high, 27)):
        angle = np.arctan2(goal[1], goal[0])   # bend in the target's azimuth
        q = np.array([u1 * np.cos(angle), u1 * np.sin(angle), u2 * np.cos(angle), u2 * np.sin(angle)])
        tip = model.forward_kinematics(q, insertion)[-1][:3, 3]
        miss = float(np.linalg.norm(tip - goal))
        if best is None or miss < best[0]:
            best = (miss, q, float(insertion))
    return best[1], best[2]


def console_picture(scene_arg, access, q, insertion, out):
    import rclpy
    from catheter_common.qos import STATE_QOS
    from catheter_msgs.msg import CatheterState, SegmentState

    domain, lock = hold_domain(60)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    log = Path(out).with_suffix('.log')
    with open(log, 'w') as stream:
        console = subprocess.Popen([str(Path(sys.executable).parent / 'catheter_console'), '--port', '0',
                                    '--ros-args', '-p', f'scene:={scene_arg}', '-p', f'access:={access}'],
                                   stdout=stream,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('scene_pictures', context=context)
    try:
        url = wait_until(lambda: (re.search(r'console at (\S+)', log.read_text()) or [None, None])[1], 60,
                         'the console to serve', between=time.sleep)
        state = CatheterState(mode='bend', insertion_measured=insertion)
        state.measured = [SegmentState(u=float(q[0]), v=float(q[1])), SegmentState(u=float(q[2]), v=float(q[3]))]
        node.create_publisher(CatheterState, 'catheter_state', STATE_QOS).publish(state)
        with Browser(width=1500, height=1000) as browser:
            browser.open(url)
            browser.wait_for("document.body.dataset.catheter === 'model'", 30)
            time.sleep(1.0)
            page = Image.open(io.BytesIO(browser.screenshot()))
            side, three_d = browser.rect('view_side'), browser.rect('view_3d')   # (x, y, width, height) px
            # the header and the three views: the panels beside them hold nothing of the scene
            page.crop((0, 0, round(side[0] + side[2]) + 6, round(three_d[1] + three_d[3]) + 6)).save(out)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        console.terminate()
        console.wait(timeout=30)
        log.unlink(missing_ok=True)
        lock.close()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('scene')
    parser.add_argument('--access', default='', help="one of the scene's accesses ('': its first)")
    parser.add_argument('--target', default='left_renal')
    parser.add_argument('--console', type=Path, default=ROOT / 'docs' / 'images' / 'console_curved.png')
    parser.add_argument('--figure', type=Path, default=ROOT / 'docs' / 'images' / 'figure_curved.png')
    args = parser.parse_args(argv)
    scene = load_scene(args.scene, args.access or None)
    model = CatheterModel(default_robot())
    q, insertion = pose_towards(model, scene, args.target)
    samples = [(0.5 * k, q * k / 10, insertion * k / 10) for k in range(11)]
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    save_figure(args.figure, scene, samples)
    console_picture(args.scene, args.access, q, insertion, args.console)
    print(f'{args.console}, {args.figure} (q {np.round(q, 3).tolist()} rad, insertion {insertion:.3f} m)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
