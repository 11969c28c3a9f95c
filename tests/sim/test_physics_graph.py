"""kinematics_node + sim_node (physics backend, aorta) + task_node as processes: a clinician's
sequence into the right renal artery, counted only because the physical catheter is inside the lumen.

The catheter comes up the left iliac (the bundled aorta's access): it leans on the aorta's right
wall, so the right renal is entered as the paper's clinician enters a branch, with no lean.
"""

import math

import numpy as np

from catheter_msgs.msg import BendVelocity, ContactState, TaskProgress
from tests.kinematics.driving import drive

STAGE_PARAMETERS = {'insertion_joint': 'insertion', 'insertion_limits': [-0.05, 0.13]}   # the scene's
BEND_RATE = 0.5          # rad/s
INSERTION_RATE = 0.01    # m/s
SEGMENT_2_FRAME = math.pi / 4   # the default robot's segment offset: segment 2's frame turned 45 deg


def bend_velocity(u=(0.0, 0.0), v=(0.0, 0.0), insertion=0.0):
    return BendVelocity(u_rate=list(u), v_rate=list(v), insertion_rate=insertion)


def test_a_wall_guided_entry_into_the_right_renal_counts_inside_the_lumen(graph, probe):
    # the stage starts 35 mm down the iliac: a straight catheter pulled back there along the right
    # wall drags its tip over the right renal's ostium (1 mm deep into its rim at 10 mm/s)
    graph.start('sim_node', params={'backend': 'mujoco', 'scene': 'cranial_phantom', 'insertion_initial_position': -0.035,
                                    **STAGE_PARAMETERS})
    graph.start('kinematics_node', params=STAGE_PARAMETERS)
    graph.start('task_node', params={'scene': 'cranial_phantom'})
    progress = probe.collect('task_progress', TaskProgress)
    contacts = probe.collect('contact_state', ContactState)
    commands = probe.publisher('bend_velocity', BendVelocity)
    progress.wait_for(timeout=60.0, what='the first task_progress')
    # the right renal leaves the aorta towards base -x; in segment 2's frame that is 135 deg
    towards = (math.cos(math.pi - SEGMENT_2_FRAME), math.sin(math.pi - SEGMENT_2_FRAME))
    distal = 0.628 / BEND_RATE
    drive(probe, commands, lambda: bend_velocity(u=(0.0, BEND_RATE * towards[0]),     # distal 36 deg
                                                 v=(0.0, BEND_RATE * towards[1])), distal)
    drive(probe, commands, lambda: bend_velocity(insertion=INSERTION_RATE), 3.0)       # slide up the wall
    drive(probe, commands, lambda: bend_velocity(u=(-BEND_RATE, 0.0)), 0.66 / BEND_RATE)  # proximal 38 deg
    drive(probe, commands, lambda: bend_velocity(insertion=INSERTION_RATE), 1.0)       # into the branch
    drive(probe, commands, lambda: bend_velocity(), 0.5)
    reached = progress.wait_for(lambda m: m.reached[m.targets.index('right_renal')], timeout=15.0,
                                what='right_renal reached')
    assert reached.physical
    index = reached.targets.index('right_renal')
    assert 0.0 < reached.max_penetration[index] <= 0.001
    assert 0.0 < reached.max_wall_force[index] < 5.0
    assert not any(np.isnan(c.force) for m in contacts.messages for c in m.contacts)
