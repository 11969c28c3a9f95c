"""Fixtures of every test: an own ROS domain, the process graph and a probe.

Discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
and every test gets a ROS domain id no other test run holds, so parallel
runs never see each other. In CI (CI=true) a skipped test is a failure: a
missing dependency must not pass as a skip.
"""

import os

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

from tests.harness import DomainAllocator, Graph, Probe  # noqa: E402 (after the environment)
from tests.reliability.netns import TwoHosts, cannot_create_namespaces  # noqa: E402

_domains = DomainAllocator()


def pytest_addoption(parser):
    # tests/reliability: short in CI by default, longer on request
    group = parser.getgroup('reliability', 'fault campaign and fuzzing (tests/reliability)')
    group.addoption('--campaign-seconds', type=float,
                    default=float(os.environ.get('CAMPAIGN_SECONDS', 30)),
                    help='length of the fault campaign, s (env CAMPAIGN_SECONDS; default 30)')
    group.addoption('--campaign-seed', type=int, default=int(os.environ.get('CAMPAIGN_SEED', 9)),
                    help='seed of the fault campaign (env CAMPAIGN_SEED; default 9)')
    group.addoption('--fuzz-examples', type=int, default=int(os.environ.get('FUZZ_EXAMPLES', 0)),
                    help='hypothesis examples per fuzzed topic (env FUZZ_EXAMPLES; '
                         '0: the short CI default)')


# A test with one of these fixtures starts processes or ROS nodes: it is not in `make test-fast`.
# (A module that starts processes by other means says so itself: pytestmark = pytest.mark.processes.)
PROCESS_FIXTURES = frozenset({'ros_domain', 'context', 'graph', 'probe', 'two_hosts'})


def pytest_collection_modifyitems(config, items):
    seconds = config.getoption('--campaign-seconds')
    for item in items:
        if PROCESS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.processes)
        # a longer fault campaign needs a longer per-test timeout than pytest.ini's
        if 'campaign_settings' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.timeout(max(180.0, seconds + 150.0)))
    # The long tests first (graph and slow), the many short pure ones after them: run two at a
    # time, the workers then finish together instead of one waiting out a long test alone.
    items.sort(key=lambda item: not (item.get_closest_marker('processes') or item.get_closest_marker('slow')))


@pytest.fixture
def ros_domain():
    """A ROS domain id held for this test only."""
    domain, lock = _domains.acquire()
    previous = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    try:
        yield domain
    finally:
        if previous is None:
            os.environ.pop('ROS_DOMAIN_ID', None)
        else:
            os.environ['ROS_DOMAIN_ID'] = previous
        lock.close()


@pytest.fixture
def context(ros_domain):
    """An rclpy context of this test's domain, for nodes built in the test process."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def graph(request, ros_domain, tmp_path):
    """Start entry points as processes; all are stopped when the test ends."""
    graph = Graph(ros_domain, tmp_path)
    request.node.catheter_graph = graph
    try:
        yield graph
    finally:
        graph.close()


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


@pytest.fixture
def probe(graph, ros_domain):
    """A test-side node in the test's domain; waits fail early if a process dies."""
    probe = Probe(ros_domain, graph)
    try:
        yield probe
    finally:
        probe.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    graph = getattr(item, 'catheter_graph', None)
    if report.failed and graph is not None and graph.processes:
        report.sections.append(('processes of the graph', graph.report()))
    if os.environ.get('CI') == 'true' and report.skipped and not hasattr(report, 'wasxfail'):
        report.outcome = 'failed'
        report.longrepr = f'skipped in CI, which must run every test: {report.longrepr}'
