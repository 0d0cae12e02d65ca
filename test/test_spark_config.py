"""The SPARK drive's parameter tables: validation, per-module lists, writes, robot.yaml."""

import dataclasses
import math
from pathlib import Path

from hypothesis import given, strategies as st
import pytest

from swerve_icr_ros.core.parameters import parameter_specs
from swerve_icr_ros.spark.config import CanBusConfig, SparkDriveConfig, SparkModulesConfig
from swerve_icr_ros.spark.parameter_writes import drive_configuration, steer_configuration
from swerve_icr_ros.spark.protocol import Parameter
import yaml  # sorts after swerve_icr_ros: the lint's order is alphabetical

CONFIG = Path(__file__).resolve().parents[1] / 'config'
TABLES = (CanBusConfig, SparkModulesConfig, SparkDriveConfig)
#: Parameters of the swerve_hardware node that belong to the node, not to the SPARK layer.
NODE_PARAMETERS = {'start_enabled', 'update_rate', 'command_timeout'}


def sections(name):
    """Return {section: parameters} of a parameter file."""
    return {key: value['ros__parameters']
            for key, value in yaml.safe_load((CONFIG / name).read_text()).items()}


def hardware_parameters(name):
    """Return what the swerve_hardware node reads from a file: /** and its own section."""
    merged = {}
    for key, values in sections(name).items():
        if key == '/**' or key.endswith('swerve_hardware'):
            merged.update(values)
    return merged


def build(section):
    """Return (CanBusConfig, SparkModulesConfig, SparkDriveConfig) from a parameter dict."""
    return tuple(cls(**{k: v for k, v in section.items()
                        if k in {s.name for s in parameter_specs(cls)}}) for cls in TABLES)


def test_every_field_that_is_a_parameter_has_one_table_and_one_default():
    names = [s.name for cls in TABLES for s in parameter_specs(cls)]
    assert len(names) == len(set(names))
    for name in ('can_interface', 'can_channel', 'can_bitrate', 'drive_can_ids',
                 'steer_offsets', 'drive_kp', 'steer_kd', 'status_periods',
                 'drive_current_limit', 'steer_current_limit', 'plausibility_margin'):
        assert name in names
    # non-parameter fields (not ROS parameters) stay out of the tables
    assert 'response_timeout' not in names and 'unique_id_wait' not in names


@pytest.mark.parametrize('file', ['robot.yaml', 'swerve.yaml'])
def test_the_parameter_files_build_valid_configs(file):
    parameters = hardware_parameters(file)
    bus, modules, drive = build(parameters)
    names = parameters['module_names']
    assert [m.name for m in modules.modules(names)] == names
    assert bus.name == 'socketcan:can0'


def test_the_robot_profile_has_no_key_the_hardware_node_would_not_declare():
    known = {s.name for cls in TABLES for s in parameter_specs(cls)} | NODE_PARAMETERS
    for key, values in sections('robot.yaml').items():
        if key.endswith('swerve_hardware'):
            assert set(values) - known == set()


def test_the_robot_profile_is_the_andymark_module():
    shared = hardware_parameters('robot.yaml')
    _, _, drive = build(shared)
    assert shared['wheel_radius'] == pytest.approx(4 * 0.0254 / 2)
    assert drive.drive_gear_ratio == 6.67
    assert drive.steer_gear_ratio == pytest.approx(71 * 40 / 48, abs=1e-4)
    assert (drive.drive_current_limit, drive.steer_current_limit) == (40, 20)
    # the wheel's free speed, 5330 rpm through 6.67:1, bounds max_wheel_speed from above
    free = 5330 / 6.67 * 2 * math.pi / 60
    assert drive.drive_free_speed == pytest.approx(free)
    assert shared['max_wheel_speed'] < 0.5 * free
    assert drive.drive_kf == pytest.approx(1 / free, rel=0.01)


def test_module_lists_derive_for_another_module_count():
    modules = SparkModulesConfig().modules(['a', 'b', 'c', 'd', 'e', 'f'])
    assert [m.drive_id for m in modules] == [1, 3, 5, 7, 9, 11]
    assert [m.steer_id for m in modules] == [2, 4, 6, 8, 10, 12]
    assert all(m.steer_offset == 0.0 and not m.drive_inverted for m in modules)
    two = SparkModulesConfig().modules(['left', 'right'])
    assert [(m.drive_id, m.steer_id) for m in two] == [(1, 2), (3, 4)]


def test_a_list_set_for_another_module_count_is_rejected_by_name():
    config = SparkModulesConfig(steer_offsets=(0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match='parameter steer_offsets needs 4 entries'):
        config.modules(['a', 'b', 'c', 'd'])


@pytest.mark.parametrize('changes, match', [
    ({'drive_can_ids': (1, 3, 5, 63)}, 'parameter drive_can_ids'),
    ({'steer_can_ids': (0, 4, 6, 8)}, 'parameter steer_can_ids'),
    ({'steer_can_ids': (1, 4, 6, 8)}, 'must all differ'),
    ({'steer_offsets': (0.0, math.nan, 0.0, 0.0)}, 'parameter steer_offsets must be finite'),
])
def test_bad_module_lists_are_rejected_naming_the_parameter(changes, match):
    with pytest.raises(ValueError, match=match):
        SparkModulesConfig(**changes)


@pytest.mark.parametrize('changes, match', [
    ({'drive_current_limit': 0}, 'parameter drive_current_limit'),
    ({'steer_current_limit': 200}, 'parameter steer_current_limit'),
    ({'plausibility_margin': 0.5}, 'parameter plausibility_margin'),
    ({'heartbeat_period': 0.2}, 'parameter heartbeat_period'),
    ({'status_periods': (20, 100, 20)}, 'parameter status_periods needs 4'),
    ({'status_timeout': 0.015}, 'parameter status_timeout must exceed'),
    ({'drive_gear_ratio': math.inf}, 'parameter drive_gear_ratio must be finite'),
])
def test_bad_drive_constants_are_rejected_naming_the_parameter(changes, match):
    with pytest.raises(ValueError, match=match):
        SparkDriveConfig(**changes)


def test_bus_bitrate_is_checked():
    with pytest.raises(ValueError, match='parameter can_bitrate'):
        CanBusConfig(can_bitrate=2_000_000)


def written(writes):
    return {w.parameter: w.value for w in writes}


@given(drive=st.integers(1, 80), steer=st.integers(1, 80),
       ramp=st.floats(0.0, 10.0))
def test_current_limits_and_ramp_are_in_the_writes(drive, steer, ramp):
    config = SparkDriveConfig(drive_current_limit=drive, steer_current_limit=steer,
                              drive_ramp_time=ramp)
    drive_writes, steer_writes = written(drive_configuration(config)), written(
        steer_configuration(config))
    for writes, limit in ((drive_writes, drive), (steer_writes, steer)):
        assert writes[Parameter.SMART_CURRENT_STALL_LIMIT] == limit
        assert writes[Parameter.SMART_CURRENT_FREE_LIMIT] == limit
        assert writes[Parameter.CURRENT_CHOP] == float(limit)
    # REV's unit is duty cycle per second: full output (1.0) in ``ramp`` seconds
    expected = 0.0 if ramp == 0 else 1.0 / ramp
    assert drive_writes[Parameter.CLOSED_LOOP_RAMP_RATE] == pytest.approx(expected)


def test_free_speeds_from_the_motor_and_the_gears():
    config = SparkDriveConfig(drive_motor_free_speed=6000.0, drive_gear_ratio=10.0,
                              steer_motor_free_speed=3000.0, steer_gear_ratio=50.0)
    assert config.drive_free_speed == pytest.approx(600 / 60 * 2 * math.pi)
    assert config.steer_free_speed == pytest.approx(60 / 60 * 2 * math.pi)


def test_configs_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SparkDriveConfig().drive_kp = 1.0
