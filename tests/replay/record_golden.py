"""Re-record the golden bags of tests/replay/golden/ after an intended change of behaviour.

    .venv/bin/python -m tests.replay.record_golden [SESSION ...]    (or: make golden)

For each session of sessions.py (default: all): write its scripted input
as a bag, play it with bag_play into kinematics_node + sim_node (both with
use_sim_time) while bag_record records rack_command, catheter_state,
joint_states and /clock, and store input + output as one bag,
tests/replay/golden/<session>/. A recording is kept only if the offline
replay (bag_replay.py) reproduces it to 1e-9; the two processes race (which
joint_states sample a tick sees, whether a /clock step is dropped), and a
recording the offline rules cannot explain, or one in which kinematics_node
missed more than MAX_LOST_PERIODS periods' worth of ticks (a starved
process loses motion), is recorded again, up to --attempts times. Runs in
a free ROS domain of the tests' allocator.
Commit the changed golden/ folders together with the change of behaviour.
"""

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from tests.harness import DomainAllocator, Graph, Probe
from tests.replay import bag_replay, replaying, sessions


# A golden run may lose this many control periods to missed ticks (a busy machine);
# the replay test widens its tolerance by the periods lost in either run.
MAX_LOST_PERIODS = 2


def record(name, attempts, out=sys.stdout):
    golden = replaying.GOLDEN / name
    for attempt in range(1, attempts + 1):
        domain, lock = DomainAllocator().acquire()
        with tempfile.TemporaryDirectory(prefix=f'golden-{name}-') as tmp:
            tmp = Path(tmp)
            input_bag, output_bag = tmp / 'input', tmp / 'output'
            replaying.write_input_bag(name, input_bag)
            group = Graph(domain, tmp)
            probe = Probe(domain, group)
            try:
                info = replaying.bag_info(input_bag)
                duration = (sessions.end_time(name) - info.start) / sessions.NS
                replaying.run_session(group, probe, input_bag, output_bag, playback_duration=duration)
            finally:
                probe.close()
                group.close()
                lock.close()
            candidate = tmp / name
            replaying.merge_golden(input_bag, output_bag, candidate, name)
            result = bag_replay.replay(candidate)
            lost = replaying.lost_periods(replaying.Recording(candidate))
            if result.matches(bag_replay.TOLERANCE) and lost <= MAX_LOST_PERIODS:
                if golden.exists():
                    shutil.rmtree(golden)
                golden.parent.mkdir(exist_ok=True)
                shutil.move(candidate, golden)
                size = sum(f.stat().st_size for f in golden.iterdir())
                print(f'{name}: recorded ({result.summary()}), {size / 1024:.1f} kB', file=out)
                return True
            print(f'{name}: attempt {attempt} not usable ({result.summary()}; {lost} control '
                  'periods lost by missed ticks); recording again', file=out)
    print(f'{name}: FAILED after {attempts} attempts', file=out)
    return False


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('sessions', nargs='*', metavar='SESSION',
                        help=f'sessions to record (default: all of {", ".join(sessions.SESSIONS)})')
    parser.add_argument('--attempts', type=int, default=5)
    options = parser.parse_args(argv)
    unknown = [name for name in options.sessions if name not in sessions.SESSIONS]
    if unknown:
        parser.error(f'unknown sessions {unknown}; choose from {list(sessions.SESSIONS)}')
    options.sessions = options.sessions or list(sessions.SESSIONS)
    ok = [record(name, options.attempts) for name in options.sessions]
    return 0 if all(ok) else 1


if __name__ == '__main__':
    raise SystemExit(main())
