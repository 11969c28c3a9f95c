"""ROS domain ids held through file locks, so that graphs on one machine never meet.

A domain is held through an flock on a file: parallel test runs, benchmarks
and soaks (and parallel developers) never see each other's nodes, and a
crashed program frees its domains with its file descriptors.
"""

import fcntl
import tempfile
from pathlib import Path

DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'catheter-ros-domains'
DOMAIN_RANGE = range(1, 101)  # Fast DDS port arithmetic stays valid below 120 on Linux


def hold_domain(preferred):
    """``preferred``, or the next ROS domain after it that nobody holds: ``(domain, lock)``.

    Keep ``lock`` (an open file) as long as the domain is in use; closing it
    frees the domain. Raises RuntimeError when every domain is held.
    """
    start = DOMAIN_RANGE.index(preferred) if preferred in DOMAIN_RANGE else 0
    for offset in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + offset) % len(DOMAIN_RANGE)]
        lock = hold_this_domain(domain)
        if lock is not None:
            return domain, lock
    raise RuntimeError(f'every ROS domain {DOMAIN_RANGE.start}-{DOMAIN_RANGE.stop - 1} is in use')


def hold_this_domain(domain):
    """Hold ``domain`` itself: the lock (an open file, as from :func:`hold_domain`), or None
    when someone else holds it."""
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    handle = open(DOMAIN_LOCKS / f'{domain}.lock', 'w')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle
