"""Constants and a bounded wait shared by the driver tests (a unique module name:
every test folder may have its own conftest)."""

import numpy as np

from catheter_driver.bus import BusError, Feedback, ServoStatus
from catheter_harness.waiting import wait_until  # noqa: F401 (the driver tests' bounded wait)

IDS = [1, 2, 3, 4]
BAUD = 1_000_000


class FakeBus:
    """A :class:`catheter_driver.bus.Bus` in place of DynamixelBus: shafts jump to whatever
    the test says, and every servo answers without an error."""

    port_name = 'fake'
    fast_sync_read = True

    def __init__(self, n):
        self.ids = list(range(1, n + 1))
        self.position = np.full(n, 2048, dtype=np.int64)
        self.goals = []
        self.is_open = False
        self.failing_reads = False   # True: read_feedback raises BusError (the reply was lost)

    def open(self):
        self.is_open = True

    def close(self):
        self.is_open = False

    def identify(self):
        return {}

    def power_cycled(self):
        return []

    def configure(self, config):
        pass

    def mark_configured(self):
        pass

    def set_torque(self, enabled):
        pass

    def reboot(self, dxl_id):
        pass

    def read_register(self, dxl_id, name):
        return 0

    def read_feedback(self):
        if self.failing_reads:
            raise BusError('no status packet (the test said so)')
        n = len(self.ids)
        return Feedback(self.position.copy(), np.zeros(n, np.int64), np.zeros(n, np.int64))

    def write_goals(self, ticks):
        self.goals.append(np.array(ticks))

    def read_status(self):
        return {i: ServoStatus(0, 5.0, 30.0) for i in self.ids}

    def find_silent(self):
        return []
