"""The handle's states: one enum for driver_node and sim_node, read as the words on the wire."""

import json

from catheter_common.names import HandleState


def test_the_handle_states_read_as_the_words_their_diagnostics_and_a_console_carry():
    assert [s.value for s in HandleState] == ['unconfigured', 'configured', 'enabled', 'estop',
                                              'fault']
    for state in HandleState:
        assert str(state) == f'{state}' == state.value and state == state.value
        assert json.dumps(state) == f'"{state.value}"'
        assert HandleState(state.value) is state
