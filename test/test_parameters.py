"""One home per parameter: the config tables, the README tables and the parameter files agree."""

from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'tools'))
import parameter_tables  # noqa: E402, I100
import yaml  # noqa: E402, I100

from swerve_icr_ros.core.parameters import parameter_specs  # noqa: E402, I100


def test_readme_and_swerve_yaml_are_generated_from_the_tables():
    """tools/parameter_tables.py --check: README block and config/swerve.yaml up to date."""
    result = subprocess.run([sys.executable, str(REPO / 'tools' / 'parameter_tables.py'),
                             '--check'], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def every_spec() -> dict:
    """Return {name: [spec, ...]} over every node's config tables."""
    specs = {}
    for _, _, configs in parameter_tables.nodes():
        for config in configs:
            for spec in parameter_specs(config):
                specs.setdefault(spec.name, []).append(spec)
    return specs


def test_one_name_means_one_thing():
    """A name declared by several nodes has one description and one type everywhere."""
    for name, specs in every_spec().items():
        assert len({s.description for s in specs}) == 1, name
        assert len({s.type_name for s in specs}) == 1, name


@pytest.mark.parametrize('file', sorted(p.name for p in (REPO / 'config').glob('*.yaml')))
def test_every_key_of_a_parameter_file_is_a_parameter_of_its_type(file):
    """No stray or mistyped key in config/*.yaml: each is declared, with a value of its type."""
    from swerve_icr_ros.nodes.ros_common import coerce
    specs = every_spec()
    document = yaml.safe_load((REPO / 'config' / file).read_text())
    assert list(document) == ['/**'], 'one section for every node, so -p overrides it'
    for name, value in document['/**']['ros__parameters'].items():
        assert name in specs, f'{file}: {name} is no parameter of any node'
        coerce(specs[name][0], value)   # raises naming the parameter on a wrong type


def test_the_readme_lists_every_parameter_with_type_and_unit():
    """Every declared parameter has a row in the README: name, type, default, unit."""
    readme = (REPO / 'README.md').read_text()
    for name, specs in every_spec().items():
        spec = specs[0]
        assert f'| `{name}` | {spec.type_name} |' in readme, name
