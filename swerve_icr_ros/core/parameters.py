"""
Parameters as data, declared once beside the config that uses them (no ROS).

Every ROS parameter of the package is a field of a frozen config dataclass, made with
:func:`parameter`: its default, description, unit and range live in that one place. The
nodes declare them from the dataclass (``nodes/ros_common.declare_config``), the README's
parameter tables are generated from it (``tools/parameter_tables.py``), and the config's
``__post_init__`` validates through :func:`check_ranges`, so a value from a parameter file,
from ``ros2 param set`` or from Python code meets the same check.
"""

import dataclasses
import math
from typing import Optional


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """
    One parameter: name, default, meaning, unit and range.

    ``low``/``high`` bound numbers (and every element of a number list); ``read_only``
    parameters are fixed at start, the others may change at run time.
    """

    name: str
    default: object
    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    read_only: bool = True

    @property
    def type_name(self) -> str:
        """Return the ROS parameter type: bool, int, double, string or <type>[]."""
        return _type_name(self.default)


def _type_name(value) -> str:
    """Return the ROS parameter type name of a Python value."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, (list, tuple)):
        return (_type_name(value[0]) if value else 'double') + '[]'
    raise TypeError(f'no ROS parameter type for {value!r}')


def parameter(default, description: str, *, unit: str = '', low: Optional[float] = None,
              high: Optional[float] = None, read_only: bool = True):
    """
    Return a dataclass field that is also a ROS parameter with this default and meaning.

    Sequences are stored as tuples, so frozen configs stay immutable.
    """
    spec = ParameterSpec('', default, description, unit, low, high, read_only)
    metadata = {'parameter': spec}
    if isinstance(default, (list, tuple)):
        value = tuple(default)
        return dataclasses.field(default_factory=lambda: value, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def parameter_specs(config_class) -> tuple:
    """Return the :class:`ParameterSpec` of every parameter field of ``config_class``."""
    return tuple(dataclasses.replace(f.metadata['parameter'], name=f.name)
                 for f in dataclasses.fields(config_class) if 'parameter' in f.metadata)


def parameter_defaults(config_class) -> dict:
    """Return {name: default} of the parameters of ``config_class``."""
    return {spec.name: spec.default for spec in parameter_specs(config_class)}


def check_ranges(config) -> None:
    """
    Raise ValueError naming the first parameter of ``config`` that is out of its range.

    Numbers must be finite and inside [low, high]; number lists element by element.
    """
    for spec in parameter_specs(type(config)):
        value = getattr(config, spec.name)
        values = value if isinstance(value, (list, tuple)) else (value,)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not math.isfinite(v):
                raise ValueError(f'parameter {spec.name} must be finite, got {value}')
            if (spec.low is not None and v < spec.low
                    or spec.high is not None and v > spec.high):
                unit = f' {spec.unit}' if spec.unit else ''
                raise ValueError(f'parameter {spec.name} = {value} is outside '
                                 f'[{spec.low}, {spec.high}]{unit}')
