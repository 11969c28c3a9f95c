"""What the reliability tests share: the driver's state from its diagnostics, and where
FakePad lives (a unique module name: every test folder may have its own helpers)."""

import time

from diagnostic_msgs.msg import DiagnosticStatus


class DriverStatus:
    """driver_node's ``bus`` diagnostic, followed from a diagnostics Collector."""

    def __init__(self, collector, node_name='driver_node'):
        self.collector = collector
        self.name = f'{node_name}: bus'
        self._cursor = 0
        self._state = None
        self._message = ''
        self._bus_errors = 0
        self._faults_seen = 0
        self._arrival = -float('inf')

    def _update(self):
        messages, arrivals = self.collector.messages, self.collector.arrivals
        while self._cursor < len(messages):
            message, arrival = messages[self._cursor], arrivals[self._cursor]
            self._cursor += 1
            for status in message.status:
                if status.name != self.name:
                    continue
                values = {kv.key: kv.value for kv in status.values}
                self._state = values.get('state', self._state)
                self._message = status.message
                self._bus_errors = int(values.get('bus_errors', self._bus_errors))
                if self._state == 'fault' or status.level == DiagnosticStatus.ERROR:
                    self._faults_seen += 1
                self._arrival = arrival

    @property
    def state(self):
        self._update()
        return self._state

    @property
    def message(self):
        self._update()
        return self._message

    def state_since(self, when):
        """The state, if reported after ``when`` (monotonic s), else None."""
        self._update()
        return self._state if self._arrival > when else None

    def snapshot(self):
        self._update()
        return (self._bus_errors, self._faults_seen)

    def reports_fault_since(self, snapshot, bus_errors_count=False):
        """True when the driver reported a fault (state ``fault``, an ERROR) after ``snapshot``;
        with ``bus_errors_count``, a bus error it counted is enough too."""
        bus_errors, faults = self.snapshot()
        return faults > snapshot[1] or (bus_errors_count and bus_errors > snapshot[0])

    def wait_state(self, state, timeout):
        """Spin (bounded) until the driver reports ``state``; returns whether it did."""
        deadline = time.monotonic() + timeout
        start = time.monotonic()
        while time.monotonic() < deadline:
            if self.state_since(start) == state:
                return True
            self.collector._probe.spin_for(0.05)
        return False
