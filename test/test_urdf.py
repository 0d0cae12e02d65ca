"""Tests of the URDF generated from the geometry: joints, links, chain and placement."""

import math
import xml.etree.ElementTree as ElementTree

from hypothesis import given, settings
import numpy as np
import pytest

from strategies import geometries
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.urdf import robot_description


def floats(text: str) -> list:
    """Return the numbers of a URDF attribute such as xyz."""
    return [float(v) for v in text.split()]


def joints(root) -> dict:
    """Return {joint name: (type, parent, child, origin xyz, axis xyz)}."""
    return {j.get('name'): (j.get('type'), j.find('parent').get('link'),
                            j.find('child').get('link'), floats(j.find('origin').get('xyz')),
                            floats(j.find('axis').get('xyz')))
            for j in root.findall('joint')}


def test_paper_robot_by_hand():
    """The paper's robot: four modules on the 1 m square's corners, wheels of 0.1 m."""
    root = ElementTree.fromstring(robot_description(SwerveGeometry.paper_robot()))
    assert root.tag == 'robot'
    found = joints(root)
    expected_corners = {'rear_left': (-0.5, 0.5), 'front_left': (0.5, 0.5),
                        'front_right': (0.5, -0.5), 'rear_right': (-0.5, -0.5)}
    assert len(found) == 8
    for module, (a, b) in expected_corners.items():
        kind, parent, child, xyz, axis = found[f'{module}_steer_joint']
        assert (kind, parent, axis) == ('continuous', 'base_link', [0.0, 0.0, 1.0])
        assert xyz == pytest.approx([a, b, 0.1])   # steering axis at the wheel centre height
        kind, drive_parent, wheel, xyz, axis = found[f'{module}_drive_joint']
        assert (kind, drive_parent, axis) == ('continuous', child, [0.0, 1.0, 0.0])
        assert xyz == [0.0, 0.0, 0.0]
        cylinder = root.find(f"link[@name='{wheel}']/visual/geometry/cylinder")
        assert float(cylinder.get('radius')) == pytest.approx(0.1)
    # The master (rear_left) wheel has its own colour; the others share one.
    materials = {link.get('name'): link.find('visual/material').get('name')
                 for link in root.findall('link')}
    wheel_materials = [materials[found[f'{m}_drive_joint'][2]] for m in expected_corners]
    assert wheel_materials[0] != wheel_materials[1]
    assert len(set(wheel_materials[1:])) == 1


@settings(max_examples=40, deadline=None)
@given(geometries())
def test_one_steer_and_one_wheel_joint_per_module(geometry):
    """Any geometry: the tree base -> steer -> wheel, at the modules' positions."""
    root = ElementTree.fromstring(robot_description(geometry, base_frame='chassis'))
    found = joints(root)
    links = [link.get('name') for link in root.findall('link')]
    assert len(links) == len(set(links)) == 1 + 2 * geometry.module_count
    assert len(found) == 2 * geometry.module_count
    children = [child for _, _, child, _, _ in found.values()]
    assert len(set(children)) == len(children)          # a tree: one parent per link
    assert set(links) - set(children) == {'chassis'}    # the root is the base frame
    for i, name in enumerate(geometry.names):
        _, parent, steer, xyz, _ = found[f'{name}_steer_joint']
        assert parent == 'chassis'
        assert xyz == pytest.approx([geometry.positions[i, 0], geometry.positions[i, 1],
                                     geometry.wheel_radius], abs=1e-12)
        _, drive_parent, _, _, _ = found[f'{name}_drive_joint']
        assert drive_parent == steer


def test_wheel_cylinder_lies_along_the_drive_axis():
    """The cylinder (axis z in URDF) turned a quarter about x has its axis along y."""
    root = ElementTree.fromstring(robot_description(SwerveGeometry.paper_robot()))
    roll, pitch, yaw = floats(root.find(
        "link[@name='rear_left_wheel_link']/visual/origin").get('rpy'))
    # R_x(roll) @ z: with roll = pi/2 the cylinder's axis (0, 0, 1) becomes (0, -1, 0).
    axis = np.array([0.0, -math.sin(roll), math.cos(roll)])
    assert (pitch, yaw) == (0.0, 0.0)
    assert np.allclose(np.abs(axis), [0.0, 1.0, 0.0])


def test_bad_sizes_are_refused():
    """A wheel or chassis without thickness is a mistake, said at once."""
    with pytest.raises(ValueError):
        robot_description(SwerveGeometry.paper_robot(), wheel_width=0.0)
