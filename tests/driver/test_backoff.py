"""The reconnect backoff (pure)."""

from catheter_driver.backoff import Backoff


def test_reconnect_backoff_doubles_to_its_maximum_and_resets():
    backoff = Backoff(0.25, 1.0)
    assert backoff.due(0.0)                    # nothing failed yet
    delays = []
    for now in (10.0, 20.0, 30.0, 40.0):
        backoff.schedule(now)
        delays.append(backoff.next_attempt - now)
        assert not backoff.due(backoff.next_attempt - 1e-9) and backoff.due(backoff.next_attempt)
    assert delays == [0.25, 0.5, 1.0, 1.0]
    backoff.reset()
    backoff.schedule(50.0)
    assert backoff.next_attempt == 50.25

