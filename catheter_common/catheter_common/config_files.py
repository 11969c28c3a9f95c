"""The files a package ships in its ``config/``: the installed share/ copy, else the source tree's.

On a Jazzy install (or in the venv, an ament prefix whose share/ links back
to the source) the ament index finds ``share/<package>/config/``: what was
installed is what runs, as everywhere in ROS. From a source tree without
the index the files are beside the package (``<package>/config/``). The
one lookup for every package's files: the insertion stage, the discovery
profile, the vessel maps, the physics.
"""

import importlib.util
from pathlib import Path

#: The insertion stage for every node that has one (a ``/**:`` parameter file).
INSERTION_STAGE_FILE = 'insertion_stage.yaml'
#: Fast DDS on the loopback interface only (the discovery default).
LOOPBACK_PROFILE = 'fastdds_loopback_only.xml'


def config_file(package, name):
    """Path of ``name`` in ``package``'s config folder: share/'s if it is there, else the source's (it may
    not exist: the caller's reader says so, naming the path)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            candidate = Path(get_package_share_directory(package)) / 'config' / name
            if candidate.is_file():
                return candidate
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise ValueError(f'no package {package!r} to take {name} from')
    return Path(spec.origin).resolve().parents[1] / 'config' / name
