"""The emulator's control commands: one table gives the usage and carries each out (no pty)."""

import pytest

from catheter_driver import control_table as ct
from catheter_driver.dxl_emulator import COMMANDS, EmulatorError, apply_command, main
from catheter_driver.emulator import EmulatedServos


class Emulator:
    """What apply_command needs of a PtyEmulator: the servos, unplug and replug."""

    def __init__(self):
        self.servos = EmulatedServos([1, 2])
        self.plugged = True

    def unplug(self):
        self.plugged = False

    def replug(self):
        self.plugged = True


def test_every_usage_names_its_command_and_help_lists_them_all(capsys):
    assert all(command.usage.split()[0] == name for name, command in COMMANDS.items())
    with pytest.raises(SystemExit):
        main(['--help'])
    shown = capsys.readouterr().out
    assert all(command.usage in shown for command in COMMANDS.values())


def test_commands_reach_the_servos_and_answer():
    emulator = Emulator()
    assert apply_command(emulator, 'no_reply 2 on') == {'ok': True}
    assert emulator.servos.servo(2).faults.no_reply
    assert apply_command(emulator, 'stall 1 on 2.5') == {'ok': True}
    assert emulator.servos.servo(1).faults.overload_after == 2.5
    assert apply_command(emulator, 'hw_error 1 overload') == {'ok': True}
    assert emulator.servos.servo(1).get('hardware_error_status') == ct.HardwareError.OVERLOAD
    apply_command(emulator, 'unplug')
    assert not emulator.plugged
    answer = apply_command(emulator, 'snapshot')
    assert answer['ok'] and set(answer['servos']) == {'1', '2'}
    assert apply_command(emulator, 'record on') == {'ok': True}
    assert apply_command(emulator, 'goals') == {'ok': True, 'goals': []}


@pytest.mark.parametrize('line, message', [
    ('', 'empty command'),
    ('jump 1', "unknown command 'jump'; commands: " + ', '.join(COMMANDS)),
    ('crc', 'crc: needs a servo ID; usage: ' + COMMANDS['crc'].usage),
    ('crc one on', "crc: servo ID must be an integer, got 'one'"),
    ('crc 1 maybe', 'crc: usage: ' + COMMANDS['crc'].usage),
    ('hw_error 1 rust', 'hw_error: usage: ' + COMMANDS['hw_error'].usage),
    ('slow 2', 'slow: usage: ' + COMMANDS['slow'].usage),
    ('record', 'record: usage: ' + COMMANDS['record'].usage),
    ('power_cycle 9', 'no emulated servo with ID 9'),
])
def test_a_bad_command_is_refused_with_its_usage(line, message):
    with pytest.raises(EmulatorError) as refused:
        apply_command(Emulator(), line)
    assert str(refused.value) == message
