"""link_quality: ages and gaps of the command stream over a sliding window, and when it warns."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catheter_kinematics.link_quality import LinkQuality, asks_for_motion

MS = 1_000_000        # ns
START = 10 ** 12      # ns: an arbitrary clock reading, far from 0 (0 means unstamped)


def steady(link, count, period_ms, age_ms, moving=True, start=START):
    """``count`` commands every ``period_ms``, each ``age_ms`` old on arrival; returns the last arrival."""
    arrival = start
    for k in range(count):
        arrival = start + k * period_ms * MS
        link.received(arrival - age_ms * MS, arrival, moving)
    return arrival


def test_a_steady_stream_is_ok_and_says_how_many_and_how_old():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 100, 20, 3)
    report = link.report(last + 5 * MS)
    assert not report.warn
    assert report.commands == 50           # 1 s of a 50 Hz stream
    assert report.commands_total == 100
    assert report.age_latest == pytest.approx(0.003) and report.age_max == pytest.approx(0.003)
    assert report.gap_latest == pytest.approx(0.02) and report.gap_max == pytest.approx(0.02)
    assert report.silent == pytest.approx(0.005)
    assert report.message == '50 commands in 1 s, age up to 3.0 ms'
    values = dict(report.values())
    assert values['commands'] == '50' and values['age_max_s'] == '0.0030' and values['gap_max_s'] == '0.0200'
    assert set(values) == {'window_s', 'commands', 'commands_total', 'age_latest_s', 'age_max_s',
                           'gap_latest_s', 'gap_max_s', 'silent_s', 'future_stamps', 'unstamped'}


def test_late_commands_warn_with_their_age():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 10, 20, 3)
    link.received(last + 20 * MS - 80 * MS, last + 20 * MS, True)
    report = link.report(last + 25 * MS)
    assert report.warn and report.age_max == pytest.approx(0.08) and report.age_latest == pytest.approx(0.08)
    assert 'commands late: age up to 0.080 s' in report.message


def test_a_gap_in_motion_warns_and_leaves_the_window_after_it():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 10, 20, 1)
    resumed = steady(link, 10, 20, 1, start=last + 300 * MS)
    report = link.report(resumed + 1 * MS)
    assert report.warn and report.gap_max == pytest.approx(0.3)
    assert 'gap of 0.300 s in the command stream' in report.message
    # a second later the gap is out of the window
    later = steady(link, 60, 20, 1, start=resumed + 20 * MS)
    assert not link.report(later + 1 * MS).warn


def test_a_stream_that_stops_in_motion_is_an_open_gap():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 10, 20, 1)
    report = link.report(last + 500 * MS)
    assert report.warn and report.silent == pytest.approx(0.5) and report.gap_max == pytest.approx(0.5)
    assert 'no command for 0.500 s in motion' in report.message
    report = link.report(last + 5000 * MS)   # long after: no commands in the window, still silent
    assert report.warn and report.commands == 0 and report.silent == pytest.approx(5.0)


def test_silence_after_a_zero_is_the_operator_letting_go():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 10, 20, 1)
    link.received(last + 20 * MS - MS, last + 20 * MS, False)     # the deadman released
    report = link.report(last + 3000 * MS)
    assert not report.warn and report.silent is None and report.message == 'no commands'
    # the next press after a long pause: zeros first, then motion; no gap is counted
    press = last + 3000 * MS
    steady(link, 5, 20, 1, moving=False, start=press)
    steady(link, 5, 20, 1, start=press + 100 * MS)
    report = link.report(press + 190 * MS)
    assert not report.warn and report.gap_max == pytest.approx(0.02)


def test_stamps_from_the_future_warn_of_unsynchronised_clocks():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    arrival = START
    for k in range(5):
        arrival = START + k * 20 * MS
        link.received(arrival + 300 * MS, arrival, True)   # the sender's clock is 0.3 s ahead
    report = link.report(arrival + MS)
    assert report.warn and report.age_max == pytest.approx(-0.3) and report.future_stamps == 5
    assert 'stamps up to 0.300 s ahead of this clock: clocks not synchronised?' in report.message


def test_unstamped_commands_count_but_have_no_age():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    link.received(0, START, True)
    link.received(0, START + 20 * MS, True)
    report = link.report(START + 21 * MS)
    assert report.unstamped == 2 and report.age_max is None and report.age_latest is None
    assert report.gap_max == pytest.approx(0.02) and not report.warn
    assert dict(report.values())['age_max_s'] == ''


def test_a_clock_that_goes_back_starts_a_new_stream():
    link = LinkQuality(age_warn=0.05, gap_warn=0.1, window=1.0)
    last = steady(link, 10, 20, 1)
    restarted = steady(link, 3, 20, 1, start=START - 10_000 * MS)  # a looping replay's clock
    report = link.report(restarted + MS)
    assert report.commands == 3 and report.gap_max == pytest.approx(0.02) and not report.warn
    assert report.commands_total == 13 and last > restarted


@pytest.mark.parametrize('name, args', [('age_warn', (0.0, 0.1, 1.0)), ('gap_warn', (0.05, -1.0, 1.0)),
                                        ('window', (0.05, 0.1, float('nan')))])
def test_bad_settings_are_refused_by_name(name, args):
    with pytest.raises(ValueError, match=name):
        LinkQuality(*args)


def test_motion_is_any_non_zero_value():
    assert not asks_for_motion([0.0, -0.0, 0.0])
    assert asks_for_motion([0.0, 1e-9]) and asks_for_motion([float('nan')])


# A stream: (gap to the previous arrival ms, age ms or None for unstamped, asks for motion).
commands = st.lists(st.tuples(st.integers(0, 400), st.one_of(st.none(), st.integers(-500, 500)),
                              st.booleans()), min_size=0, max_size=60)


@settings(max_examples=300, deadline=None)
@given(commands, st.integers(0, 3000), st.sampled_from([0.2, 1.0]), st.sampled_from([0.05, 0.2]),
       st.sampled_from([0.1, 0.3]))
def test_a_report_is_what_the_window_holds(stream, wait_ms, window, age_warn, gap_warn):
    link = LinkQuality(age_warn=age_warn, gap_warn=gap_warn, window=window)
    arrivals, arrival = [], START
    for gap_ms, age_ms, moving in stream:
        arrival += gap_ms * MS
        stamp = 0 if age_ms is None else arrival - age_ms * MS
        link.received(stamp, arrival, moving)
        arrivals.append((arrival, age_ms, moving))
    now = arrival + wait_ms * MS
    report = link.report(now)

    # brute force
    in_window = [k for k, (t, _, _) in enumerate(arrivals) if t > now - int(window * 1e9)]
    ages = [arrivals[k][1] * MS * 1e-9 for k in in_window if arrivals[k][1] is not None]  # as the module
    gaps = [(arrivals[k][0] - arrivals[k - 1][0]) * 1e-9 for k in in_window if k > 0 and arrivals[k - 1][2]]
    silent = (now - arrivals[-1][0]) * 1e-9 if arrivals and arrivals[-1][2] else None
    if silent is not None:
        gaps.append(silent)
    assert report.commands == len(in_window)
    assert report.commands_total == len(arrivals)
    assert report.unstamped == sum(1 for _, age, _ in arrivals if age is None)
    assert report.age_max == (pytest.approx(max(ages)) if ages else None)
    assert report.gap_max == (pytest.approx(max(gaps)) if gaps else None)
    assert report.silent == (pytest.approx(silent) if silent is not None else None)
    future = any(arrivals[k][1] is not None and arrivals[k][1] * MS * 1e-9 < -age_warn for k in in_window)
    late = bool(ages) and max(ages) > age_warn
    gapped = bool(gaps) and max(gaps) > gap_warn
    assert report.warn == (late or future or gapped)
    if report.age_latest is not None:
        assert report.age_latest <= report.age_max
    if report.gap_latest is not None:
        assert report.gap_latest <= report.gap_max
