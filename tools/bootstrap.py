#!/usr/bin/env python3
"""Set up the project without a ROS install: one virtual environment holding
ROS 2 Jazzy from PyPI, the built interface packages and the Python packages.

Run it with any Python 3.10-3.13 (``make setup`` does). Every step is
skipped when its inputs have not changed since it last succeeded, so a second
run takes about a second. Steps:

1. check the machine: Python version, cmake, a C compiler, make, Python.h;
2. create ``.venv`` and install ``requirements.txt`` (the one pinned list);
3. repair the build-machine paths the ROS wheels left in their CMake exports;
4. configure, build and install the interface packages into the venv
   prefix: ``catheter_msgs``, and ``tools/interfaces/tf2_msgs`` (TFMessage, for
   ``/tf``: PyPI serves no tf2_msgs for Jazzy; on a ROS install the system's
   is used, and ``tools/`` carries colcon's and rosdep's ignore markers);
5. install the ament_python packages editable and register them in the ament
   index under the venv prefix, the layout ``ros2 run`` and
   ``ament_index_python`` look up;
6. fetch three.js, the console's 3D library, from the npm registry (``npm
   pack``, the pinned version; the tarball's sha512 checked against the
   pinned integrity) into ``.venv/share/catheter_console/three``.

The venv then looks like a ROS install: ``AMENT_PREFIX_PATH=.venv`` (set by
a ``.pth`` file, so every venv program has it) finds the packages, and
``.venv/lib/<pkg>/<executable>`` are the nodes.
"""

import fcntl
import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(os.environ.get('CATHETER_VENV', ROOT / '.venv'))
REQUIREMENTS = ROOT / 'requirements.txt'
# Interface packages built into the venv: (stamp step, source folder).
# 'messages' is catheter_msgs' stamp from before tf2_msgs joined: an existing
# venv keeps its build.
INTERFACE_PACKAGES = (
    ('messages', ROOT / 'catheter_msgs'),
    ('interfaces-tf2_msgs', ROOT / 'tools' / 'interfaces' / 'tf2_msgs'),
)
PYTHON_PACKAGES = ('catheter_common', 'catheter_bags', 'catheter_link', 'catheter_harness', 'catheter_kinematics',
                   'catheter_driver', 'catheter_teleop', 'catheter_navigation', 'catheter_console', 'catheter_sim',
                   'catheter_bringup', 'catheter_evaluation')
STAMPS = VENV / '.catheter-setup'
# three.js for catheter_console's page, as the npm registry serves it: version and the tarball's integrity
# (npm's 'dist.integrity'); only these files of it are kept (the page's import map names them).
THREE_VERSION = '0.188.0'
THREE_INTEGRITY = 'sha512-GaivmqgAanchd5Jcw3qV2BY6HwWjkJsYDIuG7MHFNAiVFqrJJjgUtZR+wfCNNIfoWb7pFGcI5nywzfeyvCamYg=='
THREE_FILES = ('LICENSE', 'package.json', 'build/three.module.js', 'build/three.core.js',
               'examples/jsm/controls/OrbitControls.js')

# The message wheels were built in a manylinux image under /opt/python/cpXY-cpXY.
BUILD_MACHINE_PYTHON_INCLUDE = re.compile(r'/opt/python/cp3\d+-cp3\d+/include/python3\.\d+')
BUILD_MACHINE_NUMPY_INCLUDE = re.compile(
    r'/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include')


class SetupError(RuntimeError):
    """A problem the user must fix on the machine; the message says how."""


def log(message):
    print(f'[setup] {message}', flush=True)


def run(command, **kwargs):
    """Run a command, raising SetupError with its tail of output on failure."""
    result = subprocess.run(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kwargs)
    if result.returncode != 0:
        tail = '\n'.join(result.stdout.splitlines()[-40:])
        raise SetupError(f'command failed ({result.returncode}): {" ".join(map(str, command))}\n{tail}')
    return result.stdout


def digest(paths, extra=''):
    """A hash over file contents (directories recursively) and an extra string."""
    h = hashlib.sha256(extra.encode())
    for path in sorted(paths):
        files = sorted(p for p in Path(path).rglob('*') if p.is_file()) if Path(path).is_dir() else [Path(path)]
        for f in files:
            if '__pycache__' in f.parts or f.suffix == '.pyc' or '.egg-info' in str(f):
                continue
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def up_to_date(step, key):
    stamp = STAMPS / step
    return stamp.is_file() and stamp.read_text() == key


def mark_done(step, key):
    STAMPS.mkdir(parents=True, exist_ok=True)
    (STAMPS / step).write_text(key)


def check_machine():
    if not ((3, 10) <= sys.version_info[:2] <= (3, 13)):
        raise SetupError(f'Python {sys.version.split()[0]} is not supported: the ROS 2 Jazzy '
                         'wheels exist for CPython 3.10 to 3.13 (Debian: apt-get install python3)')
    needs = [
        ('cmake', ['cmake'], 'cmake'),
        ('a C compiler', ['cc', 'gcc', 'clang'], 'gcc'),
        ('a C++ compiler', ['c++', 'g++', 'clang++'], 'g++'),
        ('make', ['make'], 'make'),
    ]
    missing = [(what, pkg) for what, names, pkg in needs if not any(shutil.which(n) for n in names)]
    if not (Path(sysconfig.get_paths()['include']) / 'Python.h').is_file():
        missing.append(('the Python headers (Python.h)', f'python3-dev (or python{sys.version_info.major}.{sys.version_info.minor}-dev)'))
    if missing:
        lines = '\n'.join(f'  - {what}: apt-get install {pkg}' for what, pkg in missing)
        raise SetupError('building the interface packages needs tools this machine does not have:\n'
                         + lines)


def venv_python():
    return VENV / 'bin' / 'python'


def create_venv():
    if not venv_python().exists():
        log(f'creating the virtual environment {VENV}')
        try:
            run([sys.executable, '-m', 'venv', str(VENV)])
        except SetupError as exc:
            raise SetupError(f'{exc}\n(Debian: apt-get install python3-venv)') from None
    # The venv's share/ holds a package.xml for every ROS package of the
    # wheels: colcon, crawling a workspace with the venv inside, must skip it.
    (VENV / 'COLCON_IGNORE').touch()


def install_requirements():
    key = digest([REQUIREMENTS], extra=sys.version)
    if up_to_date('requirements', key):
        return False
    log('installing requirements.txt into the venv (about a minute the first time)')
    run([str(venv_python()), '-m', 'pip', 'install', '--disable-pip-version-check', '-q',
         '-r', str(REQUIREMENTS)])
    mark_done('requirements', key)
    return True


def repair_cmake_exports():
    """Point the wheels' CMake exports at this interpreter's include folders."""
    key = digest([REQUIREMENTS], extra=sys.version + 'cmake-exports-v1')
    if up_to_date('cmake-exports', key):
        return
    info = run([str(venv_python()), '-c',
                'import sysconfig, numpy; print(sysconfig.get_paths()["include"]); print(numpy.get_include())'])
    python_include, numpy_include = info.strip().splitlines()[-2:]
    repaired = 0
    for cmake_file in (VENV / 'share').rglob('*.cmake'):
        text = cmake_file.read_text(errors='surrogateescape')
        if '/opt/python/' not in text:
            continue
        new = BUILD_MACHINE_NUMPY_INCLUDE.sub(numpy_include, text)
        new = BUILD_MACHINE_PYTHON_INCLUDE.sub(python_include, new)
        if new != text:
            cmake_file.write_text(new, errors='surrogateescape')
            repaired += 1
    log(f'repaired build-machine include paths in {repaired} CMake export files')
    mark_done('cmake-exports', key)


def build_interface_package(step, source):
    """Configure, build and install the CMake interface package in ``source`` into the venv.

    Skipped when the package's files and the requirements are as at the
    last successful build (stamp ``step``).
    """
    key = digest([source, REQUIREMENTS], extra=sys.version)
    if up_to_date(step, key):
        return
    log(f'building {source.name} (about 30 s)')
    build = VENV / 'build' / source.name
    shutil.rmtree(build, ignore_errors=True)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV))
    run(['cmake', '-S', str(source), '-B', str(build),
         f'-DCMAKE_PREFIX_PATH={VENV}', f'-DCMAKE_INSTALL_PREFIX={VENV}',
         f'-DPython3_EXECUTABLE={venv_python()}', '-DBUILD_TESTING=OFF'], env=env)
    run(['cmake', '--build', str(build), '--target', 'install', '--', f'-j{os.cpu_count() or 2}'], env=env)
    mark_done(step, key)


def install_python_packages():
    sources = [ROOT / p / f for p in PYTHON_PACKAGES for f in ('setup.py', 'setup.cfg', 'package.xml', 'config')]
    key = digest([s for s in sources if s.exists()], extra=sys.version)
    if up_to_date('packages', key):
        return
    log('installing the catheter packages (editable) and registering them in the ament index')
    command = [str(venv_python()), '-m', 'pip', 'install', '--disable-pip-version-check', '-q',
               '--no-deps', '--no-build-isolation']
    for package in PYTHON_PACKAGES:
        command += ['-e', str(ROOT / package)]
    run(command)
    for package in PYTHON_PACKAGES:
        register_in_ament_index(package)
    write_environment_hook()
    mark_done('packages', key)


def register_in_ament_index(package):
    """Lay out what colcon would install, pointing back at the source tree."""
    source = ROOT / package
    marker = VENV / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    share = VENV / 'share' / package
    share.mkdir(parents=True, exist_ok=True)
    for name in ('package.xml', 'config'):
        link = share / name
        if link.is_symlink() or link.exists():
            link.unlink() if (link.is_symlink() or link.is_file()) else shutil.rmtree(link)
        if (source / name).exists():
            link.symlink_to(source / name)
    lib = VENV / 'lib' / package
    shutil.rmtree(lib, ignore_errors=True)
    lib.mkdir(parents=True)
    for executable in console_scripts(package):
        (lib / executable).symlink_to(VENV / 'bin' / executable)


def console_scripts(package):
    out = run([str(venv_python()), '-c',
               'import sys\nfrom importlib.metadata import distribution\n'
               'for ep in distribution(sys.argv[1]).entry_points:\n'
               '    ep.group == "console_scripts" and print(ep.name)', package])
    return [line for line in out.splitlines() if line.strip()]


def write_environment_hook():
    """Make every venv process see the venv as an ament prefix.

    ``.pth`` lines that start with ``import`` run at interpreter start, the
    same mechanism the wheels' bootstrapper uses for LD_LIBRARY_PATH.
    """
    site = run([str(venv_python()), '-c', 'import sysconfig; print(sysconfig.get_paths()["purelib"])'])
    hook = Path(site.strip().splitlines()[-1]) / 'catheter_ament_prefix.pth'
    hook.write_text(
        "import os, sys; os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join("
        "dict.fromkeys([sys.prefix] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]))\n")


def install_three():
    """three.js into the venv's share/catheter_console/three: ``npm pack`` of the pinned version, checked."""
    import base64
    import tarfile
    import tempfile
    target = VENV / 'share' / 'catheter_console' / 'three'
    key = f'{THREE_VERSION} {THREE_INTEGRITY}'
    if up_to_date('three', key) and all((target / f).is_file() for f in THREE_FILES):
        return
    if shutil.which('npm') is None:
        raise SetupError('the console\'s page needs three.js from the npm registry, and npm is missing: '
                         'apt-get install npm')
    log(f'fetching three.js {THREE_VERSION} (npm pack, about 4 MB)')
    with tempfile.TemporaryDirectory() as scratch:
        run(['npm', 'pack', f'three@{THREE_VERSION}', '--pack-destination', scratch, '--silent',
             '--ignore-scripts', '--no-fund', '--no-audit'], cwd=scratch)
        tarball = Path(scratch) / f'three-{THREE_VERSION}.tgz'
        algorithm, _, expected = THREE_INTEGRITY.partition('-')
        actual = base64.b64encode(hashlib.new(algorithm, tarball.read_bytes()).digest()).decode()
        if actual != expected:
            raise SetupError(f'three-{THREE_VERSION}.tgz: {algorithm} {actual} is not the pinned {expected}')
        shutil.rmtree(target, ignore_errors=True)
        with tarfile.open(tarball) as archive:
            for name in THREE_FILES:
                member = archive.getmember(f'package/{name}')
                out = target / name
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_bytes(archive.extractfile(member).read())
    mark_done('three', key)


def main():
    VENV.parent.mkdir(parents=True, exist_ok=True)
    lock_path = Path(str(VENV) + '.lock')
    with open(lock_path, 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # parallel `make` calls wait for one setup
        try:
            check_machine()
            create_venv()
            if install_requirements():
                # A reinstall rewrites the exports: repair again.
                (STAMPS / 'cmake-exports').unlink(missing_ok=True)
            repair_cmake_exports()
            for step, source in INTERFACE_PACKAGES:
                build_interface_package(step, source)
            install_python_packages()
            install_three()
        except SetupError as exc:
            print(f'[setup] error: {exc}', file=sys.stderr)
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
