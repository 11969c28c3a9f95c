"""link_node refuses to start on a configuration that would run the link open or on bad material:
exit code 2 and a line naming the setting. Started as the real entry point, all at once."""

import datetime
import os
import shutil

import pytest

from catheter_link.certs import make_site
from tests.link.linked import link_params, make_test_site

ENDPOINT = 'tls/127.0.0.1:17999'   # never listened on: each node exits before it opens a session


def _lab_file(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _cases(tmp_path):
    site, foreign = make_test_site(tmp_path)
    robot, operator = site.hosts['robot'], site.hosts['operator']
    past = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(days=200)
    expired = make_site(tmp_path / 'expired', {'robot': ['127.0.0.1']}, now=past).hosts['robot']
    open_key = tmp_path / 'open.key'
    shutil.copy(robot.key, open_key)
    os.chmod(open_key, 0o644)
    return {
        'no TLS (a tcp/ endpoint)': ('endpoint', link_params('robot', robot, 'tcp/127.0.0.1:17999')),
        'no certificate': ('tls_certificate', {**link_params('robot', robot, ENDPOINT), 'tls_certificate': ''}),
        'mutual TLS off in a lab file': ('zenoh_config: transport/link/tls/enable_mtls', {
            **link_params('operator', operator, ENDPOINT),
            'zenoh_config': _lab_file(tmp_path, 'no_mtls.json5', '{transport: {link: {tls: {enable_mtls: false}}}}')}),
        'plain TCP in a lab file': ('zenoh_config: transport/link/protocols', {
            **link_params('robot', robot, ENDPOINT),
            'zenoh_config': _lab_file(tmp_path, 'tcp.json5', '{transport: {link: {protocols: ["tcp", "tls"]}}}')}),
        'access control in a lab file': ('zenoh_config: access_control/default_permission', {
            **link_params('robot', robot, ENDPOINT),
            'zenoh_config': _lab_file(tmp_path, 'acl.json5', '{access_control: {default_permission: "allow"}}')}),
        'a key others can read': ('tls_key', {**link_params('robot', robot, ENDPOINT), 'tls_key': str(open_key)}),
        'an expired certificate': ('tls_certificate', link_params('robot', expired, ENDPOINT)),
        "another CA's certificate": ('tls_certificate', {
            **link_params('operator', operator, ENDPOINT), 'tls_certificate': str(foreign.hosts['operator'].certificate),
            'tls_key': str(foreign.hosts['operator'].key)}),
        'no role': ('role', {**link_params('robot', robot, ENDPOINT), 'role': ''}),
        "the robot's certificate of another name": ('robot_name', {
            **link_params('robot', robot, ENDPOINT), 'robot_name': 'robot-2'}),
        'a heartbeat period of 0': ('heartbeat_period', {**link_params('robot', robot, ENDPOINT),
                                                         'heartbeat_period': 0.0}),
    }


def test_each_bad_configuration_exits_2_naming_the_setting(graph, tmp_path):
    started = {what: (setting, graph.start('link_node', params=params, name=f'link_node-{k}', expect_exit=True))
               for k, (what, (setting, params)) in enumerate(_cases(tmp_path).items())}
    failures = []
    for what, (setting, process) in started.items():
        code = process.wait(timeout=60.0)
        error = [line for line in process.output().splitlines() if 'configuration error' in line]
        if code != 2 or not error or setting not in error[0]:
            failures.append(f'{what}: exit {code}, expected 2 naming {setting!r}:\n{process.output()[-600:]}')
        else:
            print(f'{what}: {error[0]}')
    assert not failures, '\n\n'.join(failures)


@pytest.mark.parametrize('role', ['robot', 'operator'])
def test_a_good_configuration_starts(graph, tmp_path, role):
    site, _ = make_test_site(tmp_path)
    node = graph.start('link_node', params=link_params(role, site.hosts[role], ENDPOINT), name=f'link_{role}')
    graph.wait_until(lambda: 'link as' in node.output(), 30.0, f'the {role} link started')
    assert node.alive
