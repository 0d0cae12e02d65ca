"""The shape of the house: layers, file sizes, what robot nodes import, where docs point."""

import ast
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'swerve_icr_ros'
ROBOT_MODULES = ('swerve_icr_ros.nodes.controller_node', 'swerve_icr_ros.nodes.hardware_node',
                 'swerve_icr_ros.nodes.sim_hardware_node', 'swerve_icr_ros.nodes.send_goal',
                 'swerve_icr_ros.spark.emulator_main')
LIBRARY = ('core', 'drive', 'spark', 'motion', 'survey')


def package_files():
    """Return every Python file of the package."""
    return sorted(PACKAGE.rglob('*.py'))


@pytest.mark.parametrize('module', ROBOT_MODULES)
def test_robot_nodes_do_not_import_matplotlib(module):
    """A node module imported in a fresh interpreter leaves matplotlib unloaded."""
    code = f'import sys, {module}; print("matplotlib" in sys.modules)'
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.strip() == 'False'


def imported_modules(path: Path) -> set:
    """Return the top-level names of every module ``path`` imports."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split('.')[0])
    return names


@pytest.mark.parametrize('layer', LIBRARY)
def test_the_library_has_no_ros(layer):
    """core, drive, spark, motion and survey import neither rclpy nor a message package."""
    ros = {'rclpy', 'rcl_interfaces', 'std_msgs', 'geometry_msgs', 'nav_msgs', 'sensor_msgs',
           'diagnostic_msgs', 'action_msgs', 'std_srvs', 'tf2_msgs', 'visualization_msgs',
           'rosgraph_msgs', 'builtin_interfaces'}
    for path in sorted((PACKAGE / layer).rglob('*.py')):
        assert not imported_modules(path) & ros, f'{path.relative_to(REPO)} imports ROS'


def test_no_package_file_is_over_400_lines():
    """Each file does one job: none over 400 lines."""
    long = {str(p.relative_to(REPO)): n for p in package_files()
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long


def test_node_constructors_are_short():
    """A node's __init__ wires; it is 40 lines at most."""
    for path in sorted((PACKAGE / 'nodes').glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name == '__init__':
                length = node.end_lineno - node.lineno + 1
                assert length <= 40, f'{path.name}:{node.lineno} __init__ has {length} lines'


def test_nothing_points_outside_the_repository():
    """Docstrings, comments and the README cite docs/design.md, never a folder beside the repo."""
    texts = package_files() + sorted((REPO / 'test').glob('*.py')) + [REPO / 'README.md']
    texts += sorted((REPO / 'config').glob('*.yaml')) + sorted((REPO / 'docs').glob('*.md'))
    for path in texts:
        text = path.read_text()
        for needle in ('../' + 'shared', 'DESIGN' + '.md'):   # split: this file is read too
            assert needle not in text, f'{path.relative_to(REPO)} cites {needle}'
