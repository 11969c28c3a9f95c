"""Replay of the golden operator sessions: through the graph, and offline through the pure tick.

The golden bags (tests/replay/golden/<session>/) hold each session's input
and what kinematics_node + sim_node published for it. A change of behaviour
fails these tests until the bags are re-recorded on purpose:

    make golden        (.venv/bin/python -m tests.replay.record_golden)
"""

import numpy as np
import pytest

from tests.replay import bag_replay, replaying, sessions

SESSIONS = list(sessions.SESSIONS)
GOLDEN_BUDGET = 400 * 1024  # bytes, all golden bags together


def _golden(name):
    path = replaying.GOLDEN / name
    if not (path / 'metadata.yaml').is_file():
        pytest.fail(f'golden bag {path} is missing: record it with make golden')
    return replaying.Recording(path)


def test_golden_bags_are_small_and_hold_inputs_and_outputs():
    total = 0
    for name in SESSIONS:
        recording = _golden(name)
        total += sum(f.stat().st_size for f in recording.path.iterdir())
        assert recording.info.custom_data['session'] == name
        for topic in (*sessions.OUTPUT_TOPICS, 'clock'):
            assert recording.messages(topic), f'{name}: no {topic}'
        # the input is exactly the scripted session
        scripted = [(t, log) for t, log, _ in sessions.input_messages(name)]
        recorded = sorted((m.topic.lstrip('/'), m.log_time) for m in replaying.read_messages(
            recording.path, topics=replaying.input_topics(recording)))
        assert recorded == sorted(scripted), f'{name}: the input differs from sessions.py'
    assert total <= GOLDEN_BUDGET, f'golden bags take {total / 1024:.0f} kB'


def test_golden_sessions_show_what_they_are_named_after():
    # the first tick starts from the measured racks ('waiting'); the operator holds
    # the deadman from the start (zero commands are commands), then releases it
    tip = replaying._state_vectors(_golden('tip_mode'))
    assert replaying.modes_in_order(tip) == ['waiting', 'tip', 'hold']
    bend = replaying._state_vectors(_golden('segment_mode'))
    assert replaying.modes_in_order(bend) == ['waiting', 'bend', 'hold']

    # deadman released mid-motion: after the last sample's timeout the racks stand still
    golden = _golden('deadman_released')
    last_input = max(stamp for stamp in (replaying.stamp_ns(m.header.stamp)
                                          for m in golden.messages('tip_velocity')))
    timeout = sessions.GRAPH['kinematics_node']['command_timeout'] * sessions.NS
    racks = golden.by_stamp('rack_command')
    moving = [t for t in sorted(racks) if t <= last_input]
    after = [racks[t] for t in sorted(racks) if t > last_input + timeout + 2 * sessions.NS // 100]
    assert len(after) > 10
    assert np.max(np.abs(replaying.positions(racks[moving[-1]]) - replaying.positions(racks[moving[0]]))) > 1e-5  # it moved
    assert all(np.array_equal(replaying.positions(a), replaying.positions(after[0])) for a in after)

    # the burst runs into the bend limits, which hold it
    burst = replaying._state_vectors(_golden('limit_burst'))
    limits = {name for state in burst.values() for name in state['limits']}
    assert {'segment_1.bend_angle', 'segment_2.bend_angle'} & limits, limits


@pytest.mark.parametrize('name', SESSIONS)
def test_offline_replay_through_the_pure_tick_matches_the_golden_output(name):
    result = bag_replay.replay(_golden(name))
    assert result.matches(bag_replay.TOLERANCE), result.summary()


def test_offline_replay_notices_a_change_of_behaviour():
    golden = _golden('tip_mode')
    changed = bag_replay.replay(golden, segment_weights=[3.0, 1.0])
    assert not changed.matches(bag_replay.TOLERANCE)
    assert changed.rack_error > 1e-7, changed.summary()


@pytest.mark.parametrize('name', SESSIONS)
def test_graph_replay_matches_the_golden_output(graph, probe, tmp_path, name, record_property):
    golden = _golden(name)
    replaying.run_session(graph, probe, golden.path, tmp_path / 'replayed')
    comparison = replaying.compare(golden, replaying.Recording(tmp_path / 'replayed'))
    record_property('replay_errors', {q: f'{e:.3g} (tolerance {comparison.tolerances[q]:.3g})'
                                      for q, e in comparison.errors.items()})
    print(f'{name}: {comparison.common_ticks}/{comparison.golden_ticks} ticks, slack {comparison.slack} ticks; ' + ', '.join(
        f'{q} {e:.3g}/{comparison.tolerances[q]:.3g}' for q, e in comparison.errors.items()))
    assert not comparison.failures(), comparison.failures()
