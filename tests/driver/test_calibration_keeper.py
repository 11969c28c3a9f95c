"""CalibrationKeeper: the zeros the driver drives from, through power cycles, REBOOTs and
calibrate (no bus: the present ticks are given)."""

import numpy as np
import pytest

from catheter_driver.calibration import (Calibration, CalibrationKeeper, load_calibration,
                                         save_calibration)
from catheter_driver.control_table import TICKS_PER_REV
from catheter_driver.units import pitch_radius

NAMES, IDS, MODE = ['a', 'b'], [1, 2], 'current_based_position'
RADIUS = pitch_radius(0.0005, 20)   # 0.03 m of travel: 3912 ticks


def keeper(path, logged=None):
    return CalibrationKeeper(str(path), NAMES, IDS, MODE, RADIUS, [1, -1], reach=[0.03, 0.03],
                             log=lambda level, message: (logged if logged is not None
                                                         else []).append((level, message)))


def write(path, zeros):
    save_calibration(str(path), Calibration(dict(zip(NAMES, zeros)), dict(zip(NAMES, IDS)), MODE))


def test_without_a_file_it_is_not_calibrated_and_counts_from_the_present_pose(tmp_path):
    logged = []
    zeros = keeper(tmp_path / 'calibration.yaml', logged)
    assert zeros.check([1500, 2500], power_cycled=[]) is False
    assert not zeros.calibrated and 'no calibration file' in zeros.problem
    assert zeros.converter.ticks_to_rack([1500, 2500]).tolist() == [0.0, 0.0]
    assert logged == [('warn', f'not calibrated: {zeros.problem}')]


def test_calibrate_writes_the_present_ticks_and_drives_from_them(tmp_path):
    path = tmp_path / 'calibration.yaml'
    zeros = keeper(path)
    zeros.check([1500, 2500], power_cycled=[])
    assert zeros.calibrate(np.array([1000, 3000])) == [1000, 3000]
    assert zeros.calibrated and zeros.problem == ''
    assert zeros.converter.zero_ticks.tolist() == [1000, 3000]
    assert load_calibration(str(path), NAMES, IDS, MODE).zeros_for(NAMES) == [1000, 3000]
    again = keeper(path)
    assert again.check([1000, 3000], power_cycled=[]) and again.converter.zero_ticks.tolist() == [
        1000, 3000]


def test_the_turns_found_after_a_power_cycle_stand_while_the_file_is_the_same(tmp_path):
    path = tmp_path / 'calibration.yaml'
    write(path, [1000, 2000 + 2 * TICKS_PER_REV])
    zeros = keeper(path)
    assert zeros.check([1000, 2000 + 2 * TICKS_PER_REV], power_cycled=[])
    # servo 2 lost power 100 ticks from its zero: it comes back within one turn
    assert zeros.check([1000, 2100], power_cycled=[2])
    assert zeros.converter.zero_ticks.tolist() == [1000, 2000]
    assert zeros.check([1000, 2100], power_cycled=[])   # servo 1's power cycle, say: kept
    assert zeros.converter.zero_ticks.tolist() == [1000, 2000]
    fresh = keeper(path)                                # without them: too far from the file's
    assert not fresh.check([1000, 2100], power_cycled=[]) and 'beyond the rack travel' in fresh.problem
    write(path, [1000, 2100])                           # another file: its own zeros
    assert zeros.check([1000, 2100], power_cycled=[])
    assert zeros.converter.zero_ticks.tolist() == [1000, 2100]


def test_an_ambiguous_turn_after_a_power_cycle_asks_for_a_calibration(tmp_path):
    path = tmp_path / 'calibration.yaml'
    write(path, [1000, 3000])
    zeros = keeper(path)
    assert zeros.check([1000, 3000], power_cycled=[])
    # servo 2 back half a turn from its zero: 2000 ticks below it, or 2096 above, fit
    assert not zeros.check([1000, 1000], power_cycled=[2])
    assert 'servo ID 2 (b) was powered off' in zeros.problem
    assert zeros.converter.zero_ticks.tolist() == [1000, 1000]   # from the present pose


def test_the_turns_a_reboot_reset_stay_for_the_next_check_until_calibrate(tmp_path):
    path = tmp_path / 'calibration.yaml'
    zeros = keeper(path)
    zeros.check([2048, 2048 + TICKS_PER_REV], power_cycled=[])
    zeros.calibrate([2048, 2048 + TICKS_PER_REV])
    zeros.rebooted(before=[2048, 2048 + TICKS_PER_REV], after=[2048, 2048])   # a turn reset
    assert zeros.converter.zero_ticks.tolist() == [2048, 2048]
    assert zeros.check([2048, 2048], power_cycled=[1])       # servo 1 lost power: checked again
    assert zeros.converter.zero_ticks.tolist() == [2048, 2048]
    zeros.calibrate([2048, 2048])                            # new zeros: no turn lost from them
    assert zeros.check([2048, 2048], power_cycled=[])
    assert zeros.converter.zero_ticks.tolist() == [2048, 2048]


def test_a_reboot_leaves_an_uncalibrated_driver_counting_from_where_it_was(tmp_path):
    zeros = keeper(tmp_path / 'calibration.yaml')
    zeros.check([1500, 2500], power_cycled=[])
    converter = zeros.converter
    zeros.rebooted(before=[1500, 2500], after=[1500, 2500 - TICKS_PER_REV])
    assert zeros.converter is converter and not zeros.calibrated


def test_lose_counts_from_the_present_pose_with_the_reason(tmp_path):
    zeros = keeper(tmp_path / 'calibration.yaml')
    zeros.check([0, 0], power_cycled=[])
    zeros.calibrate([1000, 3000])
    zeros.lose('a rack was measured beyond its travel', [9000, 3000])
    assert not zeros.calibrated and zeros.problem == 'a rack was measured beyond its travel'
    assert zeros.converter.zero_ticks.tolist() == [9000, 3000]
    assert zeros.check([1000, 3000], power_cycled=[])     # the file still stands


def test_a_calibration_that_cannot_be_written_changes_nothing(tmp_path):
    (tmp_path / 'a_file').write_text('')
    zeros = keeper(tmp_path / 'a_file' / 'calibration.yaml')
    zeros.check([1500, 2500], power_cycled=[])
    problem, converter = zeros.problem, zeros.converter
    with pytest.raises(OSError):
        zeros.calibrate([1000, 3000])
    assert not zeros.calibrated and zeros.problem == problem and zeros.converter is converter
