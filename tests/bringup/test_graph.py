"""catheter_bringup.graph: the domain a graph holds (and a held one refused), its shared options."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from catheter_bringup import graph
from catheter_harness import domains


@pytest.fixture
def locks(tmp_path, monkeypatch):
    """Domain locks of this test's own (no other run on this machine is touched)."""
    monkeypatch.setattr(domains, 'DOMAIN_LOCKS', tmp_path / 'locks')


def test_without_a_request_the_default_domain_or_the_next_free_one(locks):
    domain, first = graph.hold_graph_domain(None)
    assert domain == graph.DEFAULT_DOMAIN
    with first:
        domain, second = graph.hold_graph_domain(None)
        with second:
            assert domain == graph.DEFAULT_DOMAIN + 1
    domain, again = graph.hold_graph_domain(None)   # freed with its lock
    with again:
        assert domain == graph.DEFAULT_DOMAIN


def test_a_requested_domain_is_that_one_or_refused_when_held(locks):
    domain, lock = graph.hold_graph_domain(7)
    with lock:
        assert domain == 7
        assert domains.hold_this_domain(7) is None
        with pytest.raises(graph.DomainHeld, match='ROS domain 7 is held by another graph'):
            graph.hold_graph_domain(7)
    domain, lock = graph.hold_graph_domain(7)
    lock.close()


def test_every_graph_has_the_same_console_domain_and_output_options():
    parser = argparse.ArgumentParser()
    graph.add_graph_arguments(parser, 'somewhere')
    args = parser.parse_args([])
    assert (args.console, args.console_port, args.domain_id, args.output_dir) == (True, 8080, None, None)
    args = parser.parse_args(['--no-console', '--console-port', '0', '--domain-id', '9', '--output-dir', 'x'])
    assert (args.console, args.console_port, args.domain_id, str(args.output_dir)) == (False, 0, 9, 'x')


@pytest.mark.parametrize('command', ['catheter_demo', 'catheter_handle'])
def test_a_domain_another_graph_holds_is_refused_with_exit_2(ros_domain, tmp_path, command):
    """The test holds ``ros_domain``: a graph asked to run in it says so and starts nothing."""
    result = subprocess.run([str(Path(sys.executable).parent / command), '--domain-id', str(ros_domain),
                             '--no-console', '--output-dir', str(tmp_path / 'out')],
                            capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f'ROS domain {ros_domain} is held by another graph' in result.stderr
    assert not (tmp_path / 'out').exists()
