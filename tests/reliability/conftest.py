"""Fixtures of the reliability tests."""

import pytest

from tests.reliability.netns import TwoHosts, cannot_create_namespaces


@pytest.fixture
def two_hosts():
    """An operator and a robot network namespace joined by a veth pair (needs root)."""
    reason = cannot_create_namespaces()
    if reason:
        pytest.skip(reason)
    hosts = TwoHosts().create()
    try:
        yield hosts
    finally:
        hosts.delete()
