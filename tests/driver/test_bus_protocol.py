"""The driver core runs on a Bus: the SDK's DynamixelBus and the tests' FakeBus are both one."""

import inspect

import pytest

from catheter_driver.bus import Bus, DynamixelBus
from tests.driver.driver_helpers import BAUD, IDS, FakeBus


@pytest.mark.parametrize('bus', [DynamixelBus('/dev/null', BAUD, IDS), FakeBus(4)],
                         ids=['DynamixelBus', 'FakeBus'])
def test_the_sdk_bus_and_the_fake_bus_have_every_member_of_the_bus_protocol(bus):
    for name in Bus.__annotations__:
        assert hasattr(bus, name), name
    methods = {name: member for name, member in vars(Bus).items() if not name.startswith('_')}
    assert 'read_feedback' in methods and 'is_open' in methods
    for name, member in methods.items():
        assert hasattr(bus, name), name
        if isinstance(member, property):
            continue
        wanted = list(inspect.signature(member).parameters)[1:]     # after self
        given = list(inspect.signature(getattr(bus, name)).parameters.values())
        assert [p.name for p in given[:len(wanted)]] == wanted, name
        assert all(p.default is not p.empty for p in given[len(wanted):]), name
