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


@pytest.mark.parametrize(("chain", "name"), [(False, "vinerow.urdf"), (True, "vinerow_camera_chain.urdf")])
def test_shipped_urdf_is_the_generator_output(chain: bool, name: str) -> None:
    shipped = (resources.files("vinerow.ros") / "urdf" / name).read_text()
    flag = " --camera-chain" if chain else ""
    assert shipped == robot_urdf(camera_chain=chain), (
        f"regenerate: vinerow ros urdf{flag} > src/vinerow/ros/urdf/{name}")


@pytest.mark.parametrize("mount", [CameraMount(), CameraMount((0.1, 0.3, 0.5), (0.0, 0.0, 0.0, 1.0)),
                                   CameraMount((0.2, -0.3, 0.8), tuple(Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
                                                                      .as_quat()))])
def test_camera_chain_reproduces_the_mount(mount: CameraMount) -> None:
    """base_link -> LatCam_link (ours) composed with the driver's chain puts the optical frame at the mount."""
    joints = _joints(robot_urdf(mount=mount, camera_chain=True))
    chain = [joints[n] for n in ("camera_mount", "camera_depth_joint", "camera_depth_optical_joint")]
    assert [j[:2] for j in chain] == [("base_link", "LatCam_link"), ("LatCam_link", "LatCam_depth_frame"),
                                      ("LatCam_depth_frame", "LatCam_depth_optical_frame")]
    rot, t = Rotation.identity(), np.zeros(3)
    for j in chain:  # p_parent = R p_child + t, composed from base_link down
        t = t + rot.apply(j[2])
        rot = rot * Rotation.from_euler("xyz", j[3])  # URDF rpy: fixed axes x, y, z
    np.testing.assert_allclose(t, mount.translation_m, atol=1e-9)
    assert (rot * Rotation.from_quat(mount.quaternion_xyzw).inv()).magnitude() < 1e-8
    # the driver's optical turn as realsense2_camera publishes it (quaternion -0.5, 0.5, -0.5, 0.5)
    turn = Rotation.from_euler("xyz", chain[2][3])
    assert (turn * Rotation.from_quat([-0.5, 0.5, -0.5, 0.5]).inv()).magnitude() < 1e-8


def test_default_urdf_leaves_the_optical_chain_to_the_driver() -> None:
    root = ET.fromstring(robot_urdf())
    links = {link.attrib["name"] for link in root.findall("link")}
    assert {"base_link", "base_footprint", "LatCam_link"} <= links
    assert not {"LatCam_depth_frame", "LatCam_depth_optical_frame"} & links
    children = [j.find("child").attrib["link"] for j in root.findall("joint")]  # type: ignore[union-attr]
    assert len(children) == len(set(children)), "a frame with two parents"
    footprint = _joints(robot_urdf())["base_footprint_joint"]
    assert footprint[:2] == ("base_link", "base_footprint")
    np.testing.assert_allclose(footprint[2], [0.0, 0.0, 0.0])  # base_link is at the wheel contact points


def test_camera_frame_must_be_a_realsense_optical_frame() -> None:
    from vinerow.errors import ConfigError

    with pytest.raises(ConfigError, match="not a RealSense depth optical frame"):
        robot_urdf(mount=CameraMount(camera_frame="camera"))


def test_wheels_at_track_and_wheelbase() -> None:
    g = RobotGeometry(track_m=0.6, wheelbase_m=0.8, wheel_radius_m=0.15)
    text = robot_urdf(geometry=g)
    joints = _joints(text)
    pos = {n: tuple(v[2]) for n, v in joints.items() if n.endswith("_wheel_joint")}
    assert pos == {"front_left_wheel_joint": (0.4, 0.3, 0.15), "front_right_wheel_joint": (0.4, -0.3, 0.15),
                   "rear_left_wheel_joint": (-0.4, 0.3, 0.15), "rear_right_wheel_joint": (-0.4, -0.3, 0.15)}
    radii = {c.attrib["radius"] for c in ET.fromstring(text).iter("cylinder")}
    assert radii == {"0.15"}


def test_cli_prints_the_urdf(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros", "urdf"]) == 0
    assert capsys.readouterr().out == robot_urdf()
