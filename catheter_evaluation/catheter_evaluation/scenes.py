"""The bundled ``aaa`` and ``aaa_fevar`` scenes: their parameters, each with its reason, and their files.

catheter_navigation/config/scene_aaa.yaml and scene_aaa_fevar.yaml are this
module's output (``aaa_scene_dict`` of ``AAA``, the generator's ``aaa`` family's
geometry): ``python -m catheter_evaluation.scenes`` writes them again
after a change here, and tests/evaluation/test_bundled_scenes.py fails while
a file differs from what this module makes. No rclpy.

The model is the paper's in-vitro phantom (an abdominal aortic aneurysm from
the common iliacs to the celiac trunk, the main stent graft in place,
targets both renals and the IMA), with the literature's anatomy where the
phantom's own figures are not published.
"""

import argparse
import sys
import textwrap
from pathlib import Path

import yaml

from catheter_evaluation.anatomies import aaa_scene_dict, heights

# (key, value, unit, reason). Lengths in m; the heights are arc lengths up the aorta's centreline.
AAA_VALUES = (
    ('below_sac', 0.010, 'm', 'the sac starts 10 mm above the bifurcation (design choice)'),
    ('sac_length', 0.080, 'm', 'no source found for sac length: a design choice'),
    ('sac_radius', 0.0275, 'm', '55 mm wide: the ESVS 2019 repair threshold for men (Wanhainen et al.)'),
    ('neck_length', 0.020, 'm', '20 mm, within the standard IFU (>= 15 mm) and near the measured 21-23 mm '
                                '(Vasc Specialist Int 2020)'),
    ('neck_radius', 0.0110, 'm', '22 mm wide, within the IFU 18-32 mm (Vasc Specialist Int 2020)'),
    ('suprarenal_radius', 0.0100, 'm', 'aorta 20.1 mm wide at the left renal (Surg Radiol Anat 2013); '
                                       '19.0 mm at T12 (Jasper et al. 2014)'),
    ('distal_aorta_radius', 0.0070, 'm', 'above the bifurcation 12.6-13.7 mm wide (Fathelrahman et al.), '
                                         'a little more in an aneurysmal aorta'),
    ('aorta_turn_deg', 20.0, 'deg', 'the centreline bows anteriorly (lumbar lordosis) and its tangent turns '
                                    '20 deg posteriorly up to the hiatus (design choice)'),
    ('thoracic_length', 0.140, 'm', 'descending thoracic aorta modelled above the celiac for the access '
                                    'from above (design choice)'),
    ('renal_offset', 0.006, 'm', 'right vs left renal ostium 6.1 mm apart (Sachin et al. 2022)'),
    ('right_renal_higher', True, '', 'the right renal higher in 57 % (Sachin et al. 2022) and in 37 of 50 '
                                     '(Beregi et al. 1999)'),
    ('sma_above_renal', 0.006, 'm', 'SMA to renal 6.0 +- 5.7 mm (Sosnik & Sosnik 2020)'),
    ('celiac_above_sma', 0.018, 'm', 'celiac to SMA 18.2 +- 6.6 mm in men (Rusu et al. 2021)'),
    ('ima_height', 0.035, 'm', 'the IMA 3-4 cm above the bifurcation (Taber\'s), so from the sac'),
    ('bifurcation_angle_deg', 35.0, 'deg', 'between the common iliacs 35.0 +- 11.1 deg (scilit record of '
                                           '70 bifurcations)'),
    ('iliac_asymmetry_deg', 4.0, 'deg', 'the left iliac leaves at the smaller angle, the aorta leaning left '
                                        '(Shah et al. 1978); 4 deg a design choice'),
    ('iliac_radius', 0.0046, 'm', 'common iliac 8.5-9.8 mm wide (Ann Vasc Surg 2019)'),
    ('iliac_length', 0.055, 'm', 'common iliac 5.5-6.1 cm (Katara et al. 2023; PubMed 32896870)'),
    ('iliac_turn_deg', 25.0, 'deg', 'the common iliacs curve posteriorly into the pelvis (design choice; '
                                    'the external iliac then turns 20 deg anteriorly to the groin)'),
)
# per branch: (key, value, reason)
AAA_BRANCHES = {
    'left_renal': (
        ('distal_angle_deg', 67.3, 'aorta-left renal mean 67.3 deg, 40-115 (Stojadinovic et al. 2022)'),
        ('anterior_deg', -11.0, 'left renal -11 deg (posterior) in the axial plane (Beregi et al. 1999)'),
        ('radius', 0.0030, 'renal 5.4 +- 1.2 mm wide (Lauder et al. 2018)'),
        ('length', 0.050, 'main renal 35 +- 13 mm (Lauder et al. 2018); 50 mm modelled'),
        ('straight_past_ostium', 0.020, 'then curving caudally towards the hilum (design choice)'),
        ('caudal_turn_deg', 25.0, 'steep downward renals are common in complex AAA (Mendes, Oderich et al.); '
                                  'the amount a design choice')),
    'right_renal': (
        ('distal_angle_deg', 64.1, 'aorta-right renal mean 64.1 deg, 30-100 (Stojadinovic et al. 2022)'),
        ('anterior_deg', 24.0, 'right renal +24 deg (anterior) in the axial plane (Beregi et al. 1999)'),
        ('radius', 0.0030, 'renal 5.2 +- 1.2 mm wide (Lauder et al. 2018)'),
        ('length', 0.050, 'main renal 41 +- 15 mm (Lauder et al. 2018); 50 mm modelled'),
        ('straight_past_ostium', 0.020, 'then curving caudally (design choice)'),
        ('caudal_turn_deg', 25.0, 'as the left (design choice)')),
    'superior_mesenteric': (
        ('distal_angle_deg', 50.1, 'SMA 50.1 +- 15.9 deg (Jang, Kim, Heo), within the normal 38-65 '
                                   '(Haider & Zaheer)'),
        ('azimuth_deg', -90.0, 'anterior (-y)'),
        ('radius', 0.0035, 'no reliable source for its width: a design choice'),
        ('length', 0.070, 'design choice'),
        ('straight_past_ostium', 0.028, 'the SMA turns caudally about 28 mm past its ostium, to run down in '
                                        'front of the aorta'),
        ('caudal_turn_deg', 30.0, 'design choice')),
    'inferior_mesenteric': (
        ('distal_angle_deg', 40.0, 'no source found for an IMA angle: a design choice'),
        ('azimuth_deg', -60.0, 'anterior-left: the IMA projects left of the midline (Pennington & Soames)'),
        ('radius', 0.0019, 'IMA ostium 3.7-4.0 mm in EVAR patients (Jalil et al. 2021)'),
        ('length', 0.040, 'design choice')),
    'celiac_trunk': (
        ('distal_angle_deg', 80.0, 'no source found for a celiac angle (Petnys et al. 2018 give none in '
                                   'their abstract); caudal, as all visceral branches (Pennington & Soames)'),
        ('azimuth_deg', -85.0, 'anterior, a little to the left (Pennington & Soames)'),
        ('radius', 0.0033, 'celiac 6.6 +- 1.4 mm wide (IJARS 2021)'),
        ('length', 0.025, 'the trunk to its branching, design choice')),
}
FEVAR_VALUES = (
    ('graft_oversize', 0.15, '', 'main body 10-20 % over the seal zone (Sher & Tadros 2017): 15 % over the '
                                 'neck, and over the iliac in the left common iliac'),
)
RENAL_FENESTRATION = 0.006   # m: small renal fenestrations are 6 x 6 or 8 x 6 mm (Gomes et al. 2024)

SCENE_DIR = Path(__file__).resolve().parents[2] / 'catheter_navigation' / 'config'


def aaa_parameters(fenestrated=False):
    params = {'family': 'fevar' if fenestrated else 'aaa', 'seed': 0, 'index': 0}
    params.update({key: value for key, value, _, _ in AAA_VALUES})
    params['branches'] = {name: {key: value for key, value, _ in rows} for name, rows in AAA_BRANCHES.items()}
    if fenestrated:
        params.update({key: value for key, value, _, _ in FEVAR_VALUES})
        params['renal_fenestrations'] = {'left_renal': RENAL_FENESTRATION, 'right_renal': RENAL_FENESTRATION}
    return params


DESCRIPTIONS = {
    'aaa': 'Infrarenal abdominal aortic aneurysm from the common iliacs to above the celiac trunk: both renals, '
           'the SMA, the IMA and the celiac trunk as targets',
    'aaa_fevar': 'The aaa scene with a fenestrated main-body graft from above the SMA into the left common '
                 'iliac: both renals and the SMA through their fenestrations',
}


def scene_data(name):
    """The dict of the bundled scene ``name`` ('aaa' or 'aaa_fevar')."""
    fenestrated = name == 'aaa_fevar'
    return aaa_scene_dict(aaa_parameters(fenestrated), name, DESCRIPTIONS[name], fenestrated=fenestrated,
                          celiac_target=not fenestrated)


def _comment(text, indent):
    return textwrap.wrap(text, width=108, initial_indent='#' + ' ' * indent,
                         subsequent_indent='#' + ' ' * (indent + 4))


def _header(name):
    params = aaa_parameters(name == 'aaa_fevar')
    h = heights(params)
    lines = [
        f'# GENERATED by catheter_evaluation/catheter_evaluation/scenes.py (python -m catheter_evaluation.scenes):',
        '# edit the values there, not here; a test fails while this file differs from its output.',
        '#',
        "# The paper's in-vitro phantom (Sect. IV-C): an abdominal aortic aneurysm from the common iliacs",
        '# to the celiac trunk, the catheter coming up the left iliac on the linear stage.',
        '# Frame LPS, metres: x the patient\'s left, y posterior, z cranial, origin at the iliac bifurcation.',
        '# Every vessel is a centreline [x, y, z, r] from its distal end (the aorta from the bifurcation',
        '# up; a branch from the aorta\'s centreline outwards). Angles are the anatomists\': a branch\'s distal',
        '# angle is between it and the aorta *below* its ostium. Cadaver and CT angles are 2-D projections;',
        '# here they are 3-D angles of the centreline (the chord of its first 10 mm past the ostium).',
        '#',
        '# Accesses: up the left iliac from the groin (the default; stage travel insertion_limits), and down',
        '# the aorta from above (brachial/axillary access through the descending thoracic aorta, used in',
        '# 73 % of F/BEVAR for caudally running targets: Mirza et al. 2019).',
    ]
    if name == 'aaa':
        lines += ['# Targets: both renals, the SMA, the IMA and the celiac trunk: the stage reaches every ostium',
                  '# from both accesses (the straight tip from the groin to 250 mm, the celiac at '
                  f'{1e3 * h["celiac_trunk"]:.0f} mm).']
    else:
        lines += ['# Targets: both renals and the SMA, through their fenestrations. The IMA is covered by the',
                  '# graft (its ostium is on the sac, outside the graft, which excludes the sac: a patent IMA',
                  '# feeds type II endoleaks, Eur Radiol 2001; EJVES 2022) and no target; the celiac trunk',
                  '# is above the graft and not fenestrated here.']
    lines += ['#', '# The values (heights are arc lengths up the aorta\'s centreline):']
    for key, value, unit, reason in AAA_VALUES:
        lines += _comment(f'{key} = {value}{" " + unit if unit else ""}: {reason}', 3)
    lines.append(f'#   so: sac {1e3 * h["sac_bottom"]:.0f}-{1e3 * h["sac_top"]:.0f} mm, left renal '
                 f'{1e3 * h["left_renal"]:.0f}, right renal {1e3 * h["right_renal"]:.0f}, SMA '
                 f'{1e3 * h["superior_mesenteric"]:.0f}, celiac {1e3 * h["celiac_trunk"]:.0f}, IMA '
                 f'{1e3 * h["inferior_mesenteric"]:.0f}, top {1e3 * h["top"]:.0f} mm')
    for branch, rows in AAA_BRANCHES.items():
        lines.append(f'#   {branch}:')
        for key, value, reason in rows:
            lines += _comment(f'{key} = {value}: {reason}', 5)
    if name == 'aaa_fevar':
        for key, value, unit, reason in FEVAR_VALUES:
            lines += _comment(f'{key} = {value}: {reason}', 3)
        lines += _comment(f'renal fenestrations {1e3 * RENAL_FENESTRATION:.0f} mm (6 x 6 or 8 x 6 mm in practice: '
                          'Gomes et al. 2024), SMA 8 mm (a large fenestration: no source found for its size)', 3)
        lines += _comment('the graft\'s top between the SMA and the celiac, its seal above and below the renals', 3)
    return '\n'.join(lines) + '\n'


def scene_text(name):
    """The file's text: the header of values and reasons, then the scene as YAML."""
    body = yaml.safe_dump(scene_data(name), default_flow_style=None, sort_keys=False, width=110)
    return _header(name) + body


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m catheter_evaluation.scenes', description=__doc__.split('\n')[0])
    parser.add_argument('--check', action='store_true', help='exit 1 if a file is not current, write nothing')
    args = parser.parse_args(argv)
    stale = []
    for name in ('aaa', 'aaa_fevar'):
        path = SCENE_DIR / f'scene_{name}.yaml'
        text = scene_text(name)
        if not path.is_file() or path.read_text() != text:
            stale.append(path.name)
            if not args.check:
                path.write_text(text)
    verb = 'not current' if args.check else 'written'
    print(f'{verb}: {", ".join(stale)}' if stale else 'current')
    return 1 if (stale and args.check) else 0


if __name__ == '__main__':
    sys.exit(main())
