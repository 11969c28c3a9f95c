"""The one bounded wait of the harness: poll a condition until it holds or time runs out."""

import time

POLL = 0.01   # s between two looks when the caller has nothing to do in between


def wait_until(condition, timeout, what, between=None, detail=None):
    """Return ``condition()``'s first truthy value; AssertionError naming ``what`` after ``timeout`` s.

    ``between(seconds)`` runs between two looks, for at most ``seconds`` (an
    executor's spin_once, a liveness check); without it the wait sleeps.
    ``detail()``, if given, is added to the timeout's message (the processes' output).
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            extra = f'\n{detail()}' if detail is not None else ''
            raise AssertionError(f'timed out after {timeout} s waiting for {what}{extra}')
        if between is None:
            time.sleep(min(POLL, remaining))
        else:
            between(min(0.05, remaining))
