"""
Where the package's installed files are, in every kind of install (no ROS needed).

colcon and a plain ``pip install .`` put ``config/*.yaml`` under
``<prefix>/share/swerve_icr_ros/config`` (setup.py's data_files); an editable install and a
source checkout have them beside the package. :func:`config_file` finds a parameter file in
that order: the ament index (a sourced ROS workspace), this interpreter's prefix, the
source tree.
"""

from pathlib import Path
import sys

PACKAGE = 'swerve_icr_ros'


def share_directories() -> list:
    """Return the candidate share directories of the package, most specific first."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(PACKAGE)))
    except (ImportError, KeyError, LookupError, ValueError, OSError):
        pass   # not in a sourced workspace; the prefix or the source tree has the files
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    candidates.append(Path(__file__).resolve().parents[1])   # source tree / editable
    return candidates


def config_file(name: str = 'swerve.yaml') -> Path:
    """Return the installed parameter file ``config/<name>``; FileNotFoundError naming places."""
    for directory in share_directories():
        path = directory / 'config' / name
        if path.is_file():
            return path
    raise FileNotFoundError(f'config/{name} is in none of '
                            f'{[str(d) for d in share_directories()]}')
