"""Every node's settings are private parameters: on the parameter server (``rosparam get``) and checked at start."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from vinerow.errors import ConfigError
from vinerow.ros._node import Param, as_bool, as_choice, as_interval, as_positive, as_seed, as_str, read_params


class FakeParams:
    """The two rospy functions read_params uses, on a dict."""

    def __init__(self, given: dict[str, Any]) -> None:
        self.server = {"~" + k: v for k, v in given.items()}

    def get_param(self, name: str, default: Any) -> Any:
        return self.server.get(name, default)

    def set_param(self, name: str, value: Any) -> None:
        self.server[name] = value


SPECS = (Param("rate", 10.0, as_positive), Param("box", [0.1, 1.0], as_interval), Param("on", True, as_bool),
         Param("name", "a", as_str), Param("seed", 0, as_seed), Param("mode", "x", as_choice(("x", "y"))))


def test_read_params_defaults_given_values_and_write_back() -> None:
    fake = FakeParams({"rate": 20, "box": [0.2, 0.5], "mode": "y"})
    got = read_params(fake, SPECS)
    assert got == {"rate": 20.0, "box": (0.2, 0.5), "on": True, "name": "a", "seed": 0, "mode": "y"}
    assert fake.server["~rate"] == 20.0  # what the node uses is what rosparam get shows
    assert fake.server["~box"] == [0.2, 0.5]
    assert fake.server["~on"] is True


@pytest.mark.parametrize(("given", "match"), [
    ({"rate": 0.0}, r"~rate must be a positive"),
    ({"rate": "fast"}, r"~rate must be a number"),
    ({"rate": True}, r"~rate must be a number"),
    ({"box": [1.0, 0.1]}, r"~box must be \[low, high\] with low < high"),
    ({"box": [0.1]}, r"~box must be a list of two numbers"),
    ({"box": [0.1, "x"]}, r"~box\[1\] must be a number"),
    ({"on": "yes"}, r"~on must be true or false"),
    ({"name": 3}, r"~name must be a string"),
    ({"seed": -1}, r"~seed must be an integer >= 0"),
    ({"seed": 1.5}, r"~seed must be an integer"),
    ({"mode": "z"}, r"~mode must be one of x, y"),
])
def test_read_params_rejects_bad_values_naming_the_parameter(given: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        read_params(FakeParams(given), SPECS)


def test_node_parameter_lists_build_valid_configs() -> None:
    pytest.importorskip("rospy", reason="the node modules import ROS message packages lazily, but need genpy")
    from vinerow.ros import motion_node, plane_node

    defaults = read_params(FakeParams({}), plane_node.PLANE_PARAMS)
    config = plane_node.pipeline_config_from_params(defaults)
    assert config.plane.threshold_m == 0.01
    assert config.min_inliers == 200
    assert config.min_coverage == 0.75
    assert plane_node.pipeline_config_from_params({**defaults, "min_coverage": 0.0}).min_coverage is None
    motion = motion_node.pipeline_config_from_params(read_params(FakeParams({}), motion_node.MOTION_PARAMS))
    assert (motion.filter, motion.controller) == ("thesis", "thesis")
    with pytest.raises(ConfigError, match="~filter: unknown filter 'kalman'"):
        read_params(FakeParams({"filter": "kalman"}), motion_node.MOTION_PARAMS)
    with pytest.raises(ConfigError, match="~controller 'mission' follows a map: give it with ~plan"):
        motion_node.pipeline_config_from_params(
            read_params(FakeParams({"controller": "mission"}), motion_node.MOTION_PARAMS))


# --- with a real roscore ---------------------------------------------------------------------------------------


def rosparam(name: str) -> str:
    return subprocess.run(["rosparam", "get", name], capture_output=True, text=True, timeout=30,
                          check=True).stdout.strip()


def wait_exit(proc: subprocess.Popen[Any], timeout_s: float) -> int:
    t0 = time.monotonic()
    while proc.poll() is None:
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"node still running after {timeout_s} s")
        time.sleep(0.1)
    return int(proc.returncode)


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_parameters_are_on_the_server_and_bad_ones_stop_the_node(ros_node: Any, roscore: str, start_node: Any,
                                                                  tmp_path: Path) -> None:
    from test_ros_nodes import subscribers, wait_until

    from vinerow.ros.gamepad_node import GAMEPAD_PARAMS
    from vinerow.ros.motion_node import MOTION_PARAMS
    from vinerow.ros.odom_node import ODOM_PARAMS
    from vinerow.ros.plane_node import PLANE_PARAMS

    bad = {  # node, name, argument -> the parameter named in the one log line
        "plane": ("plane_bad", "_threshold:=-0.01", "~threshold"),
        "motion": ("motion_bad", "_filter:=kalman", "~filter"),
        "odom": ("odom_bad", "_publish_tf:=maybe", "~publish_tf"),
        "gamepad": ("gamepad_bad", "_layout:=ps4", "~layout"),
    }
    procs = {node: start_node(node, f"__name:={name}", arg) for node, (name, arg, _) in bad.items()}
    crop = start_node("plane", "__name:=plane_crop", "_crop_z:=[1.0, 0.1]")
    good = start_node("plane", "__name:=plane_params", "_threshold:=0.02", "_min_inliers:=150")
    motion = start_node("motion", "__name:=motion_params", "_controller:=tracking", "_filter:=cv")
    for node, proc in [*procs.items(), ("plane", crop)]:
        assert wait_exit(proc, 60) == 2, node
    logs = {p.name: p.read_text() for p in tmp_path.glob("*.log")}
    for node, (name, _arg, param) in bad.items():
        (text,) = [t for n, t in logs.items() if n.startswith(node) and f"/{name} not started" in t]
        lines = [ln for ln in text.splitlines() if ln.strip()]
        assert len(lines) == 1, text  # one log line, no traceback
        assert "[FATAL]" in lines[0], lines[0]
        assert param in lines[0], lines[0]
    assert any("~crop_z must be [low, high] with low < high" in t for t in logs.values())
    wait_until(lambda: "/plane_params" in subscribers(roscore, "/LatCam/depth/color/points"), 60, "plane node")
    wait_until(lambda: "/motion_params" in subscribers(roscore, "/wallinfo/LatCam_frame"), 60, "motion node")
    assert rosparam("/plane_params/threshold") == "0.02"
    assert rosparam("/plane_params/min_inliers") == "150"
    assert rosparam("/plane_params/crop_z").split() == ["-", "0.1", "-", "1.0"]  # YAML list
    assert rosparam("/plane_params/publish_rejected") == "true"
    assert rosparam("/motion_params/controller") == "tracking"
    assert rosparam("/motion_params/timeout") == "0.3"
    import rosgraph

    master = rosgraph.Master("/pytest")
    for node, params in (("plane_params", PLANE_PARAMS), ("motion_params", MOTION_PARAMS)):
        for p in params:
            assert master.hasParam(f"/{node}/{p.name}"), (node, p.name)
    assert {p.name for p in ODOM_PARAMS} == {"odom_frame", "base_frame", "use_encoder_stamp", "publish_tf"}
    assert {p.name for p in GAMEPAD_PARAMS} == {"device", "layout", "rate", "autorepeat_rate", "frame_id"}
    assert good.poll() is None
    assert motion.poll() is None


class FakeRospy(FakeParams):
    """FakeParams plus the logging set_priority uses."""

    def __init__(self, given: dict[str, Any]) -> None:
        super().__init__(given)
        self.warnings: list[str] = []

    def get_name(self) -> str:
        return "/fake"

    def logwarn(self, text: str) -> None:
        self.warnings.append(text)


@pytest.mark.parametrize("bad", [-21, 20, 1.5, "high", True])
def test_a_bad_nice_value_stops_the_node(bad: Any) -> None:
    from vinerow.ros._node import set_priority

    with pytest.raises(ConfigError, match=r"~nice"):
        set_priority(FakeRospy({"nice": bad}))


def test_nice_zero_leaves_the_priority_and_a_refused_one_warns(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from vinerow.ros._node import set_priority

    calls: list[int] = []
    monkeypatch.setattr(os, "setpriority", lambda _which, _who, value: calls.append(value))
    assert set_priority(FakeRospy({})) == 0
    assert calls == []
    assert set_priority(FakeRospy({"nice": 5})) == 5
    assert calls == [5]

    def refuse(_which: int, _who: int, _value: int) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "setpriority", refuse)
    rospy = FakeRospy({"nice": -10})
    assert set_priority(rospy) == -10
    assert len(rospy.warnings) == 1
    assert "CAP_SYS_NICE" in rospy.warnings[0]
