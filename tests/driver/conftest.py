"""Fixtures of the driver tests: emulated servos on a pty, and a bus opened on it."""

import pytest

from catheter_driver.bus import DynamixelBus
from catheter_driver.dxl_emulator import PtyEmulator
from catheter_driver.emulator import EmulatedServos
from tests.driver.driver_helpers import BAUD, IDS


@pytest.fixture
def make_emulator(tmp_path):
    """Start emulators (``make_emulator(ids=..., firmware=...)``); all stop at the end."""
    started = []

    def make(ids=IDS, **kwargs):
        servos = EmulatedServos(ids, baud=kwargs.pop('baud', BAUD), **kwargs)
        emulator = PtyEmulator(servos, link=str(tmp_path / f'ttyDXL{len(started)}'),
                               control=str(tmp_path / f'dxl{len(started)}.sock')).start()
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.stop()


@pytest.fixture
def emulator(make_emulator):
    return make_emulator()


@pytest.fixture
def bus(emulator):
    bus = DynamixelBus(emulator.port, BAUD, IDS)
    bus.open()
    yield bus
    bus.close()

