"""bench_link's pure parts: the added latency, make bench's table rows, and a machine where no
namespaces can be made (a JSON saying skipped, exit 0: the rest of make bench goes on)."""

import json

import pytest

from bench import bench_link, stats
from bench.run_all import link_rows


def _latency(p50, p99, lost=0):
    return {'to_rack_command': {'p50': p50, 'p99': p99, 'max': 2 * p99, 'n': 1334, 'late': 3,
                                'too_late': 1, 'lost': lost}}


def test_the_added_latency_is_the_link_minus_plain_dds_per_percentile():
    added = stats.added_latency({'p50': 0.004, 'p99': 0.012, 'max': 0.03}, {'p50': 0.003, 'p99': 0.008})
    assert added == pytest.approx({'p50': 0.001, 'p99': 0.004})


def test_the_table_has_both_paths_the_difference_the_losses_and_each_sides_cpu():
    cpu = {'moving': {'link_robot': 0.08, 'link_operator': 0.05}, 'holding': {'link_robot': 0.03,
                                                                             'link_operator': 0.02}}
    link = {'rate': 100.0, 'link': {'latency': _latency(0.004, 0.012), 'cpu': cpu,
                                    'peer_losses': {'moving': {'link_robot': 1, 'link_operator': 0}},
                                    'robot_link_counts': {'commands_stale': 4, 'commands_while_lost': 7,
                                                          'commands_not_relayed': 2}},
            'dds': {'latency': _latency(0.003, 0.008, lost=2)}, 'added': {'p50': 0.001, 'p99': 0.004}}
    rows = link_rows(link)
    assert rows[0][0] == '10 link' and all(row[0] == '' for row in rows[1:])
    assert [row[2] for row in rows[:4]] == ['4.0 / 12.0 / 24.0', '3 / 1 / 0', '3.0 / 8.0 / 16.0', '3 / 1 / 2']
    assert [row[4] for row in rows[:4]] == ['', 'yes', '', 'NO']
    assert rows[4][2] == '1.0 / 4.0'
    assert rows[5][2] == '1 / 0; 4 / 7 / 2'
    assert rows[6][2] == '8.0 % / 3.0 %; 5.0 % / 2.0 %'


def test_a_run_without_namespaces_says_why_in_one_row():
    assert link_rows({'skipped': 'network namespaces need root (CI runs as root)'}) == [
        ('10 link', 'skipped: network namespaces need root (CI runs as root)', '', '', '')]
    assert link_rows(None) == []


def test_without_namespaces_the_bench_writes_why_and_succeeds(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench_link, 'cannot_create_namespaces', lambda: 'network namespaces need root')
    out = tmp_path / 'link.json'
    assert bench_link.main(['--quick', '--json', str(out)]) == 0
    assert json.loads(out.read_text())['skipped'] == 'network namespaces need root'
    assert 'bench_link skipped: network namespaces need root' in capsys.readouterr().out
