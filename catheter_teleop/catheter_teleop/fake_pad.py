"""A fake joystick device for the tests and the soak: a FIFO a program writes js_event records into.

Opening the FIFO read-write never blocks, and keeps the pipe alive while the
reader (re)opens it; closing it is the pad being unplugged (the reader sees
end of file), and :meth:`FakePad.unplug` with ``remove=True`` also takes the
device file away, as the kernel does.
"""

import os

from catheter_teleop.js_event import JsEvent, encode_js_event

AXIS_FULL = 32767


class FakePad:

    def __init__(self, path, axes=8, buttons=11):
        self.path = str(path)
        self.axes = axes
        self.buttons = buttons
        self.fd = None
        self.time_ms = 0

    def plug(self, init=True, init_buttons=(), init_axes=None):
        """Create the device and send the kernel's initial state (JS_EVENT_INIT)."""
        if not os.path.exists(self.path):
            os.mkfifo(self.path)
        self.fd = os.open(self.path, os.O_RDWR | os.O_NONBLOCK)
        if init:
            axes = dict(init_axes or {})
            events = [JsEvent(0, axes.get(n, 0), True, n, True) for n in range(self.axes)]
            events += [JsEvent(0, int(n in init_buttons), False, n, True) for n in range(self.buttons)]
            self.write_events(events)

    def unplug(self, remove=True):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if remove and os.path.exists(self.path):
            os.unlink(self.path)

    def write(self, data):
        os.write(self.fd, data)

    def write_events(self, events):
        self.write(b''.join(encode_js_event(e) for e in events))

    def button(self, number, pressed):
        self.time_ms += 10
        self.write_events([JsEvent(self.time_ms, int(pressed), False, number)])

    def axis(self, number, value):
        """``value`` in kernel units (-32767..32767; up/left negative)."""
        self.time_ms += 10
        self.write_events([JsEvent(self.time_ms, int(value), True, number)])
