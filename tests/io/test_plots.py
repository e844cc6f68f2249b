"""Every figure: each axis names its quantity and unit, legends sit outside the data, reference lines are labelled,
and the y range of a filtered series ignores the filter's start-up."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from vinerow.io import plots
from vinerow.sim.world import World, block_spec
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import WheelModel


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The figures the plot functions save, kept open (drawn) for inspection."""
    kept: list[Any] = []
    original = plots.save

    def keep(fig: Any, path: Path, dpi: int = 110) -> Path:
        fig.canvas.draw()
        kept.append(fig)
        return original(fig, path, dpi)

    monkeypatch.setattr(plots, "save", keep)
    monkeypatch.setattr(plots.plt, "close", lambda _fig: None)
    return kept


CATEGORICAL = {"controller decision", "scenario"}  # axes of names, not of a quantity


def _check(fig: Any) -> None:
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            if label and label not in CATEGORICAL:  # shared x axes label only the bottom one
                assert "(" in label, f"no unit in {label!r}"
        legend = ax.get_legend()
        if legend is not None:
            box, area = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
            assert box.x0 >= area.x1 - 1 or box.y1 <= area.y0 + 1, "the legend covers the axes"
        for line in ax.get_lines():
            if line.get_linestyle() in ("--", ":"):
                assert not line.get_label().startswith("_"), "a dashed reference line without a label"
    assert any(ax.get_xlabel() for ax in fig.axes)


def _sim_result() -> Any:
    world = World.from_spec(block_spec(seed=1, rows=2, length_m=5.0))
    t = np.arange(0.0, 5.0, 0.1)
    lateral = 0.01 * np.sin(t)
    filtered = 0.6 + lateral + 0.002
    filtered[:3] = [1.24, 0.9, 0.7]  # the thesis filter's start-up
    return SimpleNamespace(
        world=world, t=t, x=1.0 + 0.2 * t, y=np.full_like(t, 0.8), lateral_error_m=lateral,
        measured_distance_m=0.6 + lateral, filtered_distance_m=filtered, heading_error_deg=np.cos(t),
        measured_heading_deg=np.cos(t) + 0.3, filtered_heading_deg=np.cos(t), collisions=[],
        decision=["goStraight"] * len(t), mode=["2wd"] * len(t), metrics={"scenario": "test"},
    )


def test_sim_figures(figures: list[Any], tmp_path: Path) -> None:
    res = _sim_result()
    plots.figure_map(res, tmp_path / "map.png")
    plots.figure_distance_angle(res, tmp_path / "da.png")
    plots.figure_timeline(res, tmp_path / "tl.png")
    for fig in figures:
        _check(fig)
    assert "x, map frame (m)" in [ax.get_xlabel() for ax in figures[0].axes]
    distance_ax = figures[1].axes[0]
    assert "base_link" in distance_ax.get_ylabel()
    lo, hi = distance_ax.get_ylim()
    assert hi < 0.7  # the filter's first samples (1.24, 0.9 m) do not set the range
    assert lo < 0.6 < hi


def test_settled_drops_the_start_up_only() -> None:
    f = np.array([1.24, 0.9, 0.61, 0.60, 0.62, 0.70])
    np.testing.assert_array_equal(plots.settled(f, (0.59, 0.65)), f[2:])
    np.testing.assert_array_equal(plots.settled(f, None), f[1:])
    assert plots.data_range(np.array([np.nan])) is None
    lo, hi = plots.data_range(np.array([1.0, 2.0]), margin=0.1)  # type: ignore[misc]
    assert (lo, hi) == pytest.approx((0.9, 2.1))


def test_other_figures(figures: list[Any], tmp_path: Path) -> None:
    path = np.column_stack([np.linspace(0, 3, 30), np.linspace(0, 1, 30) ** 2, np.zeros(30)])
    plots.figure_odometry(SimpleNamespace(path=path, lines=30, skipped=0), tmp_path / "odom.png")
    plots.figure_slip_curves(tmp_path / "terra.png", get_soil("dry sand"), 0.13, 0.08, 147.0, WheelModel(), 0.2)
    rows = [{"scenario": s, "controller": c, "filter": f, "lateral_error_rms_m": 0.01, "lateral_error_p95_m": 0.02,
             "lateral_error_max_m": 0.03, "filtered_distance_error_rms_m": 0.004,
             "measured_distance_error_rms_m": 0.005} for s in ("straight", "curved") for c, f in
            (("thesis", "thesis"), ("tracking", "cv"))]
    plots.figure_compare(rows, tmp_path / "cmp.png")
    frames = [SimpleNamespace(stamp_s=100 + i / 15, heading_raw_deg=np.sin(i / 5), heading_filtered_deg=np.sin(i / 5),
                              distance_raw_m=0.9, distance_filtered_m=0.9 + (0.4 if i == 0 else 0.0),
                              decision="goStraight" if i % 7 else "goCloser") for i in range(30)]
    plots.figure_replay(frames, "test.bag", tmp_path / "replay.png")
    assert len(figures) == 4
    for fig in figures:
        _check(fig)
    assert figures[0].axes[0].get_xlabel() == "x, odom frame (m)"
    for name in ("odom.png", "terra.png", "cmp.png", "replay.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
