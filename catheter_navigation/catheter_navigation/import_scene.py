"""import_scene: a CT segmentation's centrelines (3D Slicer, VMTK, CSV) as a scene file for this stack.

    ros2 run catheter_navigation import_scene centerlines.vtp --landmarks "0,0,0;0,0,100;30,0,0" \\
        --vessel aorta=0 --branch left_renal=1:aorta --branch left_iliac=2:aorta --access left_iliac \\
        --output scene_lab.yaml

The logic is :mod:`catheter_navigation.scene_import`; this is its command line. Exit code 2, naming the file,
curve and point, on any bad input; nothing is written then.
"""

import argparse
import sys
from pathlib import Path

from catheter_navigation import scene_import as si


def parse_options(argv):
    parser = argparse.ArgumentParser(prog='import_scene', description=__doc__.split('\n\n')[0])
    parser.add_argument('sources', nargs='+', type=Path,
                        help='centreline files: VMTK .vtp, 3D Slicer .mrk.json, CSV of x, y, z, r (one vessel each)')
    parser.add_argument('--output', type=Path, required=True, help='the scene YAML to write')
    parser.add_argument('--name', help="the scene's name (default: the output's name without scene_ and .yaml)")
    parser.add_argument('--description', default='', help="the scene's description")
    registration = parser.add_mutually_exclusive_group(required=True)
    registration.add_argument('--matrix', type=Path,
                              help='a rigid 4x4 matrix, source LPS (mm: scale 0.001, or m: scale 1) -> '
                                   'catheter_base m; text or .npy')
    registration.add_argument('--landmarks',
                              help='the iliac bifurcation, a point up the aorta, a point to the patient\'s left, in '
                                   'the source\'s coordinates: "x,y,z;x,y,z;x,y,z", a text file of three rows, or a '
                                   'Slicer markups file with three control points')
    parser.add_argument('--landmark-system', choices=si.SYSTEMS,
                        help="the landmarks' coordinate system (default: the sources', or the markups file's)")
    parser.add_argument('--landmark-units', choices=sorted(si.UNITS),
                        help="the landmarks' units (default: the sources', or the markups file's)")
    parser.add_argument('--source-system', choices=si.SYSTEMS, default='LPS',
                        help='the coordinate system of .vtp and CSV sources (default LPS; a Slicer file says its own)')
    parser.add_argument('--units', choices=('mm', 'cm', 'm'), default='mm',
                        help='the units of .vtp and CSV sources (default mm; a Slicer file says its own)')
    parser.add_argument('--radius-array', default=si.VMTK_RADIUS_ARRAY,
                        help=f'the .vtp point array of the radius (default {si.VMTK_RADIUS_ARRAY})')
    parser.add_argument('--mirror-x', action='store_true',
                        help="negate the source's x before anything else (a left-handed or mirrored export)")
    parser.add_argument('--names', type=Path, help='a mapping file: curves: {CURVE: {name, parent, target, access}}')
    parser.add_argument('--vessel', action='append', default=[], metavar='NAME=CURVE',
                        help='a vessel (no parent) from a curve (name, cell index, or FILE:CURVE; A+B joins curves '
                             'that meet end to end)')
    parser.add_argument('--branch', action='append', default=[], metavar='NAME=CURVE:PARENT',
                        help='a branch of PARENT from a curve; a target unless it is an access or --not-target')
    parser.add_argument('--access', action='append', default=[], metavar='NAME',
                        help='an access (a branch: from its far end; a vessel: from its proximal end); the first '
                             'is the default')
    parser.add_argument('--not-target', action='append', default=[], metavar='NAME',
                        help='a branch that is not a target')
    parser.add_argument('--spacing', type=float, default=si.DEFAULT_SPACING,
                        help=f'm between resampled points (default {si.DEFAULT_SPACING})')
    parser.add_argument('--insertion-limits', help="MIN,MAX m of the default access's stage travel")
    parser.add_argument('--heading-tolerance-deg', type=float, default=20.0,
                        help='the entry rule\'s heading tolerance (default 20)')
    options = parser.parse_args(argv)
    if options.names is not None and (options.vessel or options.branch or options.not_target):
        parser.error('--names or --vessel/--branch/--not-target, not both')
    return options


def _fail(message):
    print(f'import_scene: {message}', file=sys.stderr, flush=True)
    raise SystemExit(2)


def _one(values, what):
    values = set(values)
    if len(values) != 1:
        raise si.SceneImportError(f'the sources differ in {what} ({sorted(values)}): say the landmarks\' with '
                                  f'--landmark-{what.split()[-1]}')
    return values.pop()


def _registration(options, curves):
    if options.matrix is not None:
        return si.registration_from_matrix(si.read_matrix(options.matrix), f'--matrix {options.matrix.name}')
    path = Path(options.landmarks)
    if path.is_file():
        points, system, units = si.read_landmarks(path)
    elif ';' in options.landmarks:
        points, system, units = si.parse_landmarks(options.landmarks), None, None
    else:
        raise si.SceneImportError(f'--landmarks {options.landmarks!r}: neither a file nor "x,y,z;x,y,z;x,y,z"')
    system = options.landmark_system or system or _one((c.system for c in curves), 'coordinate system')
    units = options.landmark_units or units or _one((c.units for c in curves), 'units')
    if system not in si.SYSTEMS or units not in si.UNITS:
        raise si.SceneImportError(f'--landmarks: system {system!r} or units {units!r} unknown')
    return si.registration_from_landmarks(points, system, units, options.mirror_x)


def _limits(text):
    if text is None:
        return None
    try:
        low, high = (float(v) for v in text.replace(' ', '').split(','))
    except ValueError:
        raise si.SceneImportError(f'--insertion-limits {text!r}: expected MIN,MAX in m') from None
    if not low <= high:
        raise si.SceneImportError(f'--insertion-limits {text!r}: MIN is above MAX')
    return (low, high)


def main(argv=None):
    options = parse_options(sys.argv[1:] if argv is None else argv)
    try:
        curves = si.read_sources(options.sources, options.radius_array, options.units, options.source_system)
        registration = _registration(options, curves)
        if options.names is not None:
            naming = si.read_naming(options.names)
            if options.access:
                naming = si.Naming(naming.entries, tuple(options.access))
        else:
            naming = si.naming_from_flags(options.vessel, options.branch, options.access, options.not_target)
        if not naming.entries:
            for curve in curves:
                print(f'  {si.describe(curve, registration, options.mirror_x)}')
            raise si.SceneImportError('no curve named: give --names FILE or --vessel/--branch (the curves read '
                                      'are listed above)')
        name = options.name or options.output.name.removesuffix('.yaml').removesuffix('.yml').removeprefix('scene_')
        result = si.build_scene(curves, registration, naming, options.spacing, options.mirror_x, name,
                                options.description, _limits(options.insertion_limits),
                                options.heading_tolerance_deg)
    except ValueError as exc:
        _fail(str(exc))
    for line in result.messages:
        print(line)
    for line in result.warnings:
        print(f'import_scene: {line}', file=sys.stderr)
    if result.unnamed:
        print('left out (not named):')
        for line in result.unnamed:
            print(f'  {line}')
    options.output.write_text(result.text)
    print(f'wrote {options.output}: {len(result.scene["vessels"])} vessel(s), '
          f'{len(result.scene.get("branches", []))} branch(es)', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
