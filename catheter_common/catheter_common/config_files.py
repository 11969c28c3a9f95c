"""The files catheter_common ships in its ``config/``: the installed share/ copy, else the source's.

On a Jazzy install (or in the venv, an ament prefix) the ament index finds
``share/catheter_common/config/``; from a source tree without the index the
files are beside the package.
"""

from pathlib import Path

#: The insertion stage for every node that has one (a ``/**:`` parameter file).
INSERTION_STAGE_FILE = 'insertion_stage.yaml'
#: Fast DDS on the loopback interface only (the discovery default).
LOOPBACK_PROFILE = 'fastdds_loopback_only.xml'


def config_file(name):
    """Path of ``name`` in catheter_common's config folder (it may not exist)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidate = Path(get_package_share_directory('catheter_common')) / 'config' / name
            if candidate.is_file():
                return candidate
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(__file__).resolve().parents[1] / 'config' / name
