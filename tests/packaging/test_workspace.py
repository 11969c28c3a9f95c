"""The two ways of installing the workspace.

1. The venv that ``make setup`` makes looks like a ROS install: every package
   in the ament index under the venv prefix, every node where ``ros2 run``
   looks (``<prefix>/lib/<package>/<executable>``).
2. The same tree builds with colcon as in a Jazzy workspace, and the install
   space has the executables and an importable catheter_msgs.
"""

import os
import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from tools import bootstrap

pytestmark = pytest.mark.processes   # setup and colcon run as processes

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
PYTHON_PACKAGES = list(bootstrap.PYTHON_PACKAGES)
PACKAGES = ['catheter_msgs'] + PYTHON_PACKAGES


# Files a user passes by path after `ros2 pkg prefix`: installed to share/<package>/config/.
SHIPPED_CONFIG = ['catheter_common/config/fastdds_loopback_only.xml',
                  'catheter_common/config/insertion_stage.yaml',
                  'catheter_kinematics/config/kinematics.yaml',
                  'catheter_sim/config/catheter.rviz']


def console_scripts(package):
    return sorted(ep.name for ep in distribution(package).entry_points if ep.group == 'console_scripts')


@pytest.mark.parametrize('package', PACKAGES)
def test_venv_is_an_ament_prefix_for(package):
    assert (VENV / 'share/ament_index/resource_index/packages' / package).is_file()
    assert Path(get_package_prefix(package)) == VENV
    assert (Path(get_package_share_directory(package)) / 'package.xml').is_file()


@pytest.mark.parametrize('package', PYTHON_PACKAGES)
def test_every_node_is_where_ros2_run_looks(package):
    for executable in console_scripts(package):
        path = VENV / 'lib' / package / executable
        assert path.is_file() and os.access(path, os.X_OK), path


def test_setup_is_idempotent_and_quiet_when_nothing_changed():
    result = subprocess.run([sys.executable, str(ROOT / 'tools/bootstrap.py')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ''  # no step ran again


@pytest.mark.parametrize('missing, package', [('cmake', 'cmake'), ('cc', 'gcc'), ('make', 'make')])
def test_a_missing_build_tool_names_the_debian_package(monkeypatch, missing, package):
    real_which = bootstrap.shutil.which
    absent = {'cc': {'cc', 'gcc', 'clang'}}.get(missing, {missing})
    monkeypatch.setattr(bootstrap.shutil, 'which', lambda name: None if name in absent else real_which(name))
    with pytest.raises(bootstrap.SetupError, match=f'apt-get install {package}'):
        bootstrap.check_machine()


def test_workspace_builds_with_colcon(tmp_path):
    env = dict(os.environ, CMAKE_PREFIX_PATH=str(VENV), AMENT_PREFIX_PATH=str(VENV))
    build = subprocess.run(
        [str(VENV / 'bin/colcon'), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', str(ROOT), '--build-base', str(tmp_path / 'build'),
         '--install-base', str(tmp_path / 'install'),
         '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-4000:] + build.stderr[-4000:]
    assert f'Summary: {len(PACKAGES)} packages finished' in build.stdout, build.stdout[-2000:]

    install = tmp_path / 'install'
    for package in PYTHON_PACKAGES:
        for executable in console_scripts(package):
            path = install / package / 'lib' / package / executable
            assert path.is_file() and os.access(path, os.X_OK), path
        assert (install / package / 'share' / package / 'package.xml').is_file()
    for config in SHIPPED_CONFIG:
        assert (install / config.split('/')[0] / 'share' / config).is_file(), config

    # After sourcing the install space, catheter_msgs comes from it, not the venv.
    check = subprocess.run(
        ['bash', '-c', f'source {install}/setup.bash && {sys.executable} -c '
         '"import catheter_msgs.msg as m; print(m.__file__); m.CatheterState(); m.BendVelocity()"'],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr
    assert check.stdout.strip().startswith(str(install / 'catheter_msgs')), check.stdout
