"""The session's end: scripted_operator's ``session`` diagnostic (with each cannulate goal's result), and
the demo ending on it (every target reached, or the rest given up) instead of holding until its timeout."""

import math
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from catheter_msgs.action import Cannulate
from catheter_msgs.msg import TaskProgress
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.demo import OPERATOR_SESSION_STATUS, Observer, Session, summarise, target_verdict
from catheter_bringup.scripted.scripted_operator_node import ScriptedOperatorNode

GAVE_UP = {'left_renal': 'the tip did not drop into the ostium in 60 mm of advance'}


def operator_status(context, finished, guided):
    node = ScriptedOperatorNode(context=context)
    published = []
    try:
        node.diagnostics.publish = published.extend
        node.finished, node.guided = finished, guided
        if guided:
            node.operator.gave_up = dict(GAVE_UP)
        node.publish_diagnostics()
    finally:
        node.destroy_node()
    (status,) = published
    return status, {v.key: v.value for v in status.values}


def test_the_operator_says_while_it_steers_and_when_it_is_done(context):
    status, values = operator_status(context, finished=False, guided=True)
    assert status.name == OPERATOR_SESSION_STATUS and values['done'] == 'false'
    status, values = operator_status(context, finished=True, guided=False)
    assert status.level == DiagnosticStatus.OK and values == {'done': 'true', 'given_up': ''}


def test_a_target_given_up_is_a_warn_naming_it_and_why(context):
    status, values = operator_status(context, finished=True, guided=True)
    assert status.level == DiagnosticStatus.WARN and values['given_up'] == 'left_renal'
    assert 'left_renal: the tip did not drop' in status.message


def test_the_demo_ends_on_the_operator_giving_up_and_exits_non_zero(tmp_path, capsys):
    observer = SimpleNamespace(operator_done=False, given_up='')
    message = DiagnosticArray(status=[DiagnosticStatus(
        name=OPERATOR_SESSION_STATUS, level=DiagnosticStatus.WARN, message='done; given up: left_renal: why',
        values=[KeyValue(key='done', value='true'), KeyValue(key='given_up', value='left_renal')])])
    Observer._on_diagnostics(observer, message)
    assert observer.operator_done and 'left_renal' in observer.given_up
    code = summarise(Session(None, [], False, given_up=observer.given_up), load_scene('cranial_phantom'), tmp_path)
    assert code == 1
    assert 'given up: left_renal' in capsys.readouterr().out


def test_the_operator_reports_each_goals_result_and_the_demo_tables_it(context, tmp_path, capsys):
    node = ScriptedOperatorNode(context=context)
    published = []
    try:
        node.diagnostics.publish = published.extend
        node.results = {'left_renal': Cannulate.Result(error_code=Cannulate.Result.NONE, time=12.3,
                                                       path_length=0.074, max_wall_force=0.14, attempts=1),
                        'right_renal': Cannulate.Result(error_code=Cannulate.Result.GAVE_UP, attempts=3)}
        node.operator.gave_up = {'right_renal': 'GAVE_UP: the tip did not drop into the ostium'}
        node.finished = True
        node.publish_diagnostics()
    finally:
        node.destroy_node()
    (status,) = published
    assert status.name == OPERATOR_SESSION_STATUS and status.level == DiagnosticStatus.WARN
    observer = SimpleNamespace()
    Observer._on_diagnostics(observer, DiagnosticArray(status=[status]))
    assert observer.operator_done and observer.session_seen
    assert observer.goal_results == {'left_renal': 'NONE 12.3 s 74 mm 0.14 N 1 attempt',
                                     'right_renal': 'GAVE_UP 0.0 s 0 mm 0.00 N 3 attempts'}
    assert observer.given_up_why == {'right_renal': 'GAVE_UP: the tip did not drop into the ostium'}
    summarise(Session(None, [], False, given_up=observer.given_up, goal_results=observer.goal_results),
              load_scene('cranial_phantom'), tmp_path)
    table = capsys.readouterr().out
    assert 'NONE 12.3 s 74 mm 0.14 N 1 attempt' in table and 'superior_mesenteric' in table


def test_the_summary_says_per_target_entered_or_why_not(tmp_path, capsys):
    progress = TaskProgress(targets=['left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric'],
                            reached=[True, False, False, False], reached_after=[12.0, math.nan, math.nan, math.nan])
    why = {'right_renal': 'OUT_OF_REACH: right_renal is out of reach: its turn from the left_iliac access is 116 '
                          'deg, more than the bends\' 74 deg; from above (the aorta access) it is 64 deg',
           'superior_mesenteric': 'OUT_OF_REACH: superior_mesenteric is out of reach: it is behind the graft '
                                  'main_body, which has no fenestration for it',
           'inferior_mesenteric': 'GAVE_UP: inferior_mesenteric: given up after 3 attempts: the tip did not drop '
                                  'into the ostium'}
    summarise(Session(progress, [], False, given_up_why=why), load_scene('cranial_phantom'), tmp_path)
    out = capsys.readouterr().out
    assert 'left_renal: entered' in out
    assert ('right_renal: out of reach: its turn from the left_iliac access is 116 deg, more than the bends\' '
            '74 deg; from above (the aorta access) it is 64 deg') in out
    assert 'superior_mesenteric: it is behind the graft main_body, which has no fenestration for it' in out
    assert 'inferior_mesenteric: failed: GAVE_UP: inferior_mesenteric: given up after 3 attempts' in out
    assert target_verdict(False, 'the kinematic plan: behind the graft main_body, which has no fenestration '
                                 'for it') == 'the kinematic plan: behind the graft main_body, which has no fenestration for it'
    assert target_verdict(False, 'the kinematic plan: no pose').startswith('out of reach: the kinematic plan')
