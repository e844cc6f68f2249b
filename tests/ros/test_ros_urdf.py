"""The URDF: generated from RobotGeometry and CameraMount, shipped file up to date, mount round trip."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from importlib import resources

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vinerow.cli import main
from vinerow.config import CameraMount, RobotGeometry
from vinerow.ros.urdf import robot_urdf


def _joints(text: str) -> dict[str, tuple[str, str, np.ndarray, np.ndarray]]:
    root = ET.fromstring(text)
    out = {}
    for j in root.findall("joint"):
        o = j.find("origin")
        assert o is not None
        out[j.attrib["name"]] = (j.find("parent").attrib["link"], j.find("child").attrib["link"],  # type: ignore[union-attr]
                                 np.array(o.attrib["xyz"].split(), float), np.array(o.attrib["rpy"].split(), float))
    return out


def test_shipped_urdf_is_the_generator_output() -> None:
    shipped = (resources.files("vinerow.ros") / "urdf" / "vinerow.urdf").read_text()
    assert shipped == robot_urdf(), "regenerate: vinerow ros urdf > src/vinerow/ros/urdf/vinerow.urdf"


@pytest.mark.parametrize("mount", [CameraMount(), CameraMount((0.1, 0.3, 0.5), (0.0, 0.0, 0.0, 1.0)),
                                   CameraMount((0.2, -0.3, 0.8), tuple(Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
                                                                      .as_quat()))])
def test_camera_joint_reproduces_the_mount(mount: CameraMount) -> None:
    j = _joints(robot_urdf(mount=mount))["camera_mount"]
    assert j[:2] == ("base_link", "LatCam_depth_optical_frame")
    np.testing.assert_allclose(j[2], mount.translation_m, atol=1e-9)
    r_urdf = Rotation.from_euler("xyz", j[3])  # URDF rpy: fixed axes x, y, z
    assert (r_urdf * Rotation.from_quat(mount.quaternion_xyzw).inv()).magnitude() < 1e-8


def test_wheels_at_track_and_wheelbase() -> None:
    g = RobotGeometry(track_m=0.6, wheelbase_m=0.8, wheel_radius_m=0.15)
    text = robot_urdf(geometry=g)
    joints = _joints(text)
    pos = {n: tuple(v[2][:2]) for n, v in joints.items() if n.endswith("_wheel_joint")}
    assert pos == {"front_left_wheel_joint": (0.4, 0.3), "front_right_wheel_joint": (0.4, -0.3),
                   "rear_left_wheel_joint": (-0.4, 0.3), "rear_right_wheel_joint": (-0.4, -0.3)}
    radii = {c.attrib["radius"] for c in ET.fromstring(text).iter("cylinder")}
    assert radii == {"0.15"}


def test_cli_prints_the_urdf(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros", "urdf"]) == 0
    assert capsys.readouterr().out == robot_urdf()
