"""vinerow.io: files in and out: PCD point clouds, ROS 1 / ROS 2 bags without ROS (read, write, replay
through the pipeline), PointCloud2 encoding, the simulator's reports (CSV, JSON, HTML) and every figure
(:mod:`vinerow.io.plots`), and the evdev gamepad.

Lazy imports: matplotlib is loaded only when a figure is drawn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.io.bags import bag_topics, open_clouds, read_clouds, write_cloud_bag
    from vinerow.io.jsonable import to_jsonable
    from vinerow.io.pcd import parse_pcd, read_pcd, write_pcd
    from vinerow.io.plots import figure_distance_angle, figure_map, figure_odometry, figure_slip_curves, plot_map
    from vinerow.io.pointcloud import decode_pointcloud2, encode_xyz
    from vinerow.io.replay import ReplayResult, replay_bag, write_outputs
    from vinerow.io.report import compare_table, read_trajectory_csv, write_compare, write_run

_EXPORTS = {
    "parse_pcd": "vinerow.io.pcd",
    "read_pcd": "vinerow.io.pcd",
    "write_pcd": "vinerow.io.pcd",
    "bag_topics": "vinerow.io.bags",
    "open_clouds": "vinerow.io.bags",
    "read_clouds": "vinerow.io.bags",
    "write_cloud_bag": "vinerow.io.bags",
    "decode_pointcloud2": "vinerow.io.pointcloud",
    "encode_xyz": "vinerow.io.pointcloud",
    "ReplayResult": "vinerow.io.replay",
    "replay_bag": "vinerow.io.replay",
    "write_outputs": "vinerow.io.replay",
    "compare_table": "vinerow.io.report",
    "read_trajectory_csv": "vinerow.io.report",
    "write_compare": "vinerow.io.report",
    "write_run": "vinerow.io.report",
    "figure_distance_angle": "vinerow.io.plots",
    "figure_map": "vinerow.io.plots",
    "figure_odometry": "vinerow.io.plots",
    "figure_slip_curves": "vinerow.io.plots",
    "plot_map": "vinerow.io.plots",
    "to_jsonable": "vinerow.io.jsonable",
}
__all__ = [
    "ReplayResult",
    "bag_topics",
    "compare_table",
    "decode_pointcloud2",
    "encode_xyz",
    "figure_distance_angle",
    "figure_map",
    "figure_odometry",
    "figure_slip_curves",
    "open_clouds",
    "parse_pcd",
    "plot_map",
    "read_clouds",
    "read_pcd",
    "read_trajectory_csv",
    "replay_bag",
    "to_jsonable",
    "write_cloud_bag",
    "write_compare",
    "write_outputs",
    "write_pcd",
    "write_run",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
