"""make eval's command line (catheter_evaluation.evaluate), without physics: no anatomy to run."""

import json

from catheter_evaluation import evaluate


def test_the_command_line_defaults():
    args = evaluate.parse_args([])
    assert (args.anatomies, args.seed, args.jobs, args.output) == (30, 2026, 2, 'build/eval')
    assert (args.timeout, args.baseline_leg_limit, args.baseline_settle) == (60.0, 10.0, 1.0)


def test_no_anatomies_print_an_empty_table_and_write_the_files(tmp_path, capsys):
    assert evaluate.main(['--anatomies', '0', '--jobs', '1', '--output', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith('make eval: 0 anatomies of seed 2026, 1 jobs;')
    assert 'N             0            0' in out and 'baseline failed: none' in out
    back = json.loads((tmp_path / 'results.json').read_text())
    assert back['command_line'] == ['python', '-m', 'catheter_evaluation.evaluate', '--anatomies', '0', '--jobs',
                                    '1', '--output', str(tmp_path)]
    assert back['goals'] == [] and back['anatomies'] == [] and back['n_anatomies'] == 0
    assert (tmp_path / 'figures.png').is_file() and (tmp_path / 'figures_baseline.png').is_file()
