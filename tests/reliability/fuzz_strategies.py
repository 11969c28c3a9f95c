"""Hypothesis strategies of hostile messages for every subscribed topic, and the
oracles that say which of them a node must refuse (no rclpy in the oracles).

Values: NaN, +-inf, huge (1e300), tiny (5e-324), signed zeros, any float;
arrays empty, short, oversized (hundreds of entries); names wrong, duplicate,
empty, non-ASCII; frames unknown; stamps in the future, far past, negative,
out of order, nanoseconds beyond a second.
"""

import math

from hypothesis import strategies as st

NAMES = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
FRAMES = ['catheter_base', 'catheter_tip']

nasty_floats = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, -5e-324, 0.0, -0.0,
                     1e9, -1e9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-0.01, max_value=0.01))

stamps = st.tuples(
    st.one_of(st.integers(min_value=-2**31, max_value=2**31 - 1),
              st.sampled_from([0, 1, -1, 2**31 - 1, -2**31])),
    st.one_of(st.integers(min_value=0, max_value=2**32 - 1), st.sampled_from([0, 999_999_999])))

frames = st.one_of(st.sampled_from(FRAMES + ['', 'map', 'catheter_base ', 'CATHETER_TIP', 'world']),
                   st.text(max_size=20))

names_lists = st.one_of(
    st.just(list(NAMES)),
    st.permutations(NAMES).map(list),
    st.lists(st.sampled_from(NAMES + ['rack_5', '', 'insertion', 'räck_1']), max_size=8),
    st.lists(st.text(max_size=8), max_size=6),
    st.just(NAMES + NAMES),
    st.just([f'rack_{i}' for i in range(300)]))

positions_lists = st.one_of(
    st.lists(nasty_floats, min_size=4, max_size=4),
    st.lists(nasty_floats, max_size=8),
    st.lists(st.floats(min_value=-0.002, max_value=0.002), min_size=4, max_size=4),
    st.just([0.0] * 300))


def joint_state_fields():
    """(names, positions, velocity, effort, stamp)."""
    return st.tuples(names_lists, positions_lists,
                     st.lists(nasty_floats, max_size=6), st.lists(nasty_floats, max_size=6), stamps)


def rates_lists():
    return st.one_of(st.lists(nasty_floats, min_size=2, max_size=2),
                     st.lists(nasty_floats, max_size=5),
                     st.lists(st.floats(min_value=-0.2, max_value=0.2), min_size=2, max_size=2),
                     st.just([0.0] * 300))


def twist_fields():
    """(frame, (x, y, z), stamp)."""
    return st.tuples(frames, st.tuples(nasty_floats, nasty_floats, nasty_floats), stamps)


def bend_fields():
    """(u_rates, v_rates, insertion_rate, stamp)."""
    return st.tuples(rates_lists(), rates_lists(), nasty_floats, stamps)


def joy_fields():
    """(axes, buttons, stamp); buttons int32."""
    buttons = st.one_of(st.lists(st.integers(0, 1), max_size=12),
                        st.lists(st.integers(-2**31, 2**31 - 1), max_size=12),
                        st.just([0] * 400))
    axes = st.one_of(st.lists(nasty_floats, max_size=10),
                     st.lists(st.floats(-1.0, 1.0), max_size=10),
                     st.just([0.0] * 400))
    return st.tuples(axes, buttons, stamps)


def segment_fields():
    """(u, v, bend_angle, bend_plane, curvature, length) of one SegmentState."""
    return st.tuples(*[nasty_floats] * 6)


def catheter_state_fields():
    """(measured segments, commanded segments, insertion_measured, mode, stamp)."""
    return st.tuples(st.one_of(st.lists(segment_fields(), max_size=4), st.just([(0.0,) * 6] * 200)),
                     st.lists(segment_fields(), max_size=3), nasty_floats,
                     st.one_of(st.sampled_from(['hold', 'tip', 'waiting', '']), st.text(max_size=10)),
                     stamps)


# --- oracles: what the contract says must be refused --------------------------------------

def finite(values):
    return all(math.isfinite(v) for v in values)


def joint_vector_refused(names, positions, expected, ignore_unknown=False, allow_subset=False):
    """Why a JointState's (names, positions) must be refused, or None."""
    if len(names) != len(positions):
        return 'length'
    if len(set(names)) != len(names):
        return 'duplicate'
    if not ignore_unknown and any(n not in expected for n in names):
        return 'unknown'
    if not allow_subset and any(n not in names for n in expected):
        return 'missing'
    if not finite([p for n, p in zip(names, positions) if n in expected]):
        return 'not finite'
    return None


def tip_refused(frame, velocity, max_speed):
    if frame not in FRAMES:
        return 'frame'
    if not finite(velocity):
        return 'not finite'
    if math.sqrt(sum(v * v for v in velocity)) > max_speed:
        return 'speed'
    return None


def bend_refused(u, v, insertion, segments, max_rate, max_insertion):
    if len(u) != segments or len(v) != segments:
        return 'length'
    if not finite(list(u) + list(v)):
        return 'not finite'
    if max(abs(x) for x in list(u) + list(v)) > max_rate:
        return 'rate'
    if not math.isfinite(insertion):
        return 'insertion not finite'
    if abs(insertion) > max_insertion:
        return 'insertion speed'
    return None


def joy_refused(axes, buttons):
    if not all(math.isfinite(a) and abs(a) <= 1.0 + 1e-3 for a in axes):
        return 'axes'
    if not all(b in (0, 1) for b in buttons):
        return 'buttons'
    return None
