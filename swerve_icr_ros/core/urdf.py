"""
The robot's URDF, generated from its geometry (no ROS): what ``robot_description`` carries.

One tree per robot: ``base_link``, and per module a steer link on a continuous joint
``<module>_steer_joint`` (base_link -> steer link, at the module's position p_i, axis z) and a
wheel link on a continuous joint ``<module>_drive_joint`` (steer link -> wheel, axis y, a
cylinder of the wheel radius r). The joint names are the contract's (docs/design.md §5.4),
so ``joint_states`` drives the model in RViz through robot_state_publisher.

base_link is on the floor (REP-105's planar odometry has z = 0), so each steering axis is
placed at the wheel's centre height, z = r: a steer angle of 0 points the wheel along
base_link's x, and a positive drive angle rolls it forward.
"""

import math
import xml.etree.ElementTree as ElementTree

from swerve_icr_ros.core.kinematics import SwerveGeometry

#: RGBA of the model's parts; the master module's wheel is coloured apart.
COLOURS = {
    'chassis': (0.6, 0.6, 0.65, 1.0),
    'steer': (0.3, 0.3, 0.3, 1.0),
    'wheel': (0.1, 0.1, 0.1, 1.0),
    'master_wheel': (0.9, 0.45, 0.0, 1.0),
}


def steer_link(geometry: SwerveGeometry, i: int) -> str:
    """Return the name of module i's steer link, ``<module>_steer_link``."""
    return f'{geometry.names[i]}_steer_link'


def wheel_link(geometry: SwerveGeometry, i: int) -> str:
    """Return the name of module i's wheel link, ``<module>_wheel_link``."""
    return f'{geometry.names[i]}_wheel_link'


def _number(value: float) -> str:
    """Return a float as URDF text: shortest round-trip form."""
    return repr(float(value))


def _xyz(*values: float) -> str:
    """Return a URDF triple (xyz, rpy or size)."""
    return ' '.join(_number(v) for v in values)


def _link(robot, name: str, shape: str, size: dict, origin: tuple, material: str):
    """Add a link with one visual (``shape`` with ``size`` attributes) at ``origin`` (xyz, rpy)."""
    link = ElementTree.SubElement(robot, 'link', name=name)
    visual = ElementTree.SubElement(link, 'visual')
    ElementTree.SubElement(visual, 'origin', xyz=_xyz(*origin[0]), rpy=_xyz(*origin[1]))
    shape_element = ElementTree.SubElement(ElementTree.SubElement(visual, 'geometry'), shape)
    for key, value in size.items():
        shape_element.set(key, value)
    ElementTree.SubElement(visual, 'material', name=material)
    return link


def _continuous_joint(robot, name: str, parent: str, child: str, xyz: tuple, axis: tuple):
    """Add a continuous joint from ``parent`` to ``child`` at ``xyz`` turning about ``axis``."""
    joint = ElementTree.SubElement(robot, 'joint', name=name, type='continuous')
    ElementTree.SubElement(joint, 'parent', link=parent)
    ElementTree.SubElement(joint, 'child', link=child)
    ElementTree.SubElement(joint, 'origin', xyz=_xyz(*xyz), rpy=_xyz(0.0, 0.0, 0.0))
    ElementTree.SubElement(joint, 'axis', xyz=_xyz(*axis))
    return joint


def robot_description(geometry: SwerveGeometry, base_frame: str = 'base_link',
                      robot_name: str = 'swerve_icr_ros', wheel_width: float = 0.05,
                      chassis_thickness: float = 0.05) -> str:
    """
    Return the URDF (an XML string) of the robot described by ``geometry``.

    The chassis is drawn as a plate over the modules' bounding box, on top of the wheels
    (from z = 2r); each steer link as a thin column from the wheel's centre up to it; each
    wheel as a cylinder of radius r and ``wheel_width`` (m) whose axis is the steer link's
    y. Only visuals: the model is for display, not for a physics simulator.
    """
    if not (wheel_width > 0.0 and chassis_thickness > 0.0):
        raise ValueError('wheel_width and chassis_thickness must be > 0 m')
    r = geometry.wheel_radius
    robot = ElementTree.Element('robot', name=robot_name)
    for name, rgba in COLOURS.items():
        material = ElementTree.SubElement(robot, 'material', name=name)
        ElementTree.SubElement(material, 'color', rgba=_xyz(*rgba))

    low = geometry.positions.min(axis=0)
    high = geometry.positions.max(axis=0)
    centre = (low + high) / 2.0
    size = high - low + 2.0 * r   # the plate reaches over the wheels
    _link(robot, base_frame, 'box',
          {'size': _xyz(size[0], size[1], chassis_thickness)},
          ((centre[0], centre[1], 2.0 * r + chassis_thickness / 2.0), (0.0, 0.0, 0.0)),
          'chassis')

    column = 0.15 * r
    for i in range(geometry.module_count):
        a, b = geometry.positions[i]
        steer, wheel = steer_link(geometry, i), wheel_link(geometry, i)
        _link(robot, steer, 'cylinder', {'radius': _number(column), 'length': _number(r)},
              ((0.0, 0.0, r / 2.0), (0.0, 0.0, 0.0)), 'steer')
        # A URDF cylinder's axis is its z: a quarter turn about x lays it along y.
        _link(robot, wheel, 'cylinder', {'radius': _number(r), 'length': _number(wheel_width)},
              ((0.0, 0.0, 0.0), (math.pi / 2.0, 0.0, 0.0)),
              'master_wheel' if i == geometry.master else 'wheel')
        _continuous_joint(robot, geometry.steer_joint(i), base_frame, steer, (a, b, r),
                          (0.0, 0.0, 1.0))
        _continuous_joint(robot, geometry.drive_joint(i), steer, wheel, (0.0, 0.0, 0.0),
                          (0.0, 1.0, 0.0))
    ElementTree.indent(robot)
    return '<?xml version="1.0"?>\n' + ElementTree.tostring(robot, encoding='unicode') + '\n'
