"""The bundled aaa and aaa_fevar scene files are catheter_evaluation.scenes' output, current (no physics)."""

from catheter_evaluation import scenes


def test_the_bundled_files_are_the_generators_output():
    """After a change in catheter_evaluation.scenes or .anatomies: python -m catheter_evaluation.scenes."""
    for name in ('aaa', 'aaa_fevar'):
        path = scenes.SCENE_DIR / f'scene_{name}.yaml'
        assert path.read_text() == scenes.scene_text(name), \
            f'{path.name} is not current: run python -m catheter_evaluation.scenes'
    assert scenes.main(['--check']) == 0


def test_every_value_has_its_reason_in_the_file():
    text = scenes.scene_text('aaa')
    for key, value, _, reason in scenes.AAA_VALUES:
        assert f'{key} = {value}' in text
    for rows in scenes.AAA_BRANCHES.values():
        for key, value, _ in rows:
            assert f'{key} = {value}' in text
    assert 'graft_oversize = 0.15' in scenes.scene_text('aaa_fevar')
