"""Built-in scenarios: a world generated from a few parameters, the camera's artefacts, and the run's settings.

``default``: the 4-row block (rows 2.5 m apart, 30 m long, posts every 5 m),
the robot follows row 0's left face from its start to its end at 0.6 m on
firm soil with the best chain (tracking controller, CV filter); the thesis
chain (B.7 filter, B.4 controller) is ``controller="thesis", filter_name="thesis"``.
``block``: the whole block, every row side, with the mission controller
(row ends, headland turns; ``vinerow.control.rows``).  The others are the
suite of ``vinerow compare``: ``straight``, ``curved``, ``gaps``, ``noisy``
(rough, porous canopy; speckle and floating depth at posts), ``dropouts``
(30 % of the depth pixels missing) and ``sun`` (sunlight artefacts).
``block_gaps``: the block with a 1 m, 2 m and 3 m gap in every row.
``endurance``: 4 rows of 250 m with a 1 m and a 2 m gap every 25 m and 30 %
dropped pixels, the whole-block mission (2 km of row sides); ``endurance_clean``
is the same block without the gaps and the dropped pixels (same rows, length
and seeds), the reference for endurance's lateral RMS.

:func:`run_scenario` builds the world, camera, pipeline, arbiter and robot
and runs the closed loop; it is what ``vinerow sim`` calls.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from vinerow.control.plan import BlockPlan
from vinerow.control.rows import MissionConfig
from vinerow.control.tracking import TrackingConfig
from vinerow.errors import ConfigError
from vinerow.pipeline import CONTROLLERS, FILTERS, PipelineConfig, RowPipeline
from vinerow.records import ControllerName, FilterName
from vinerow.sim.camera import CameraConfig
from vinerow.sim.loop import FrameHook, LoopConfig, ProgressCallback, SimResult, run_closed_loop
from vinerow.sim.metrics import (
    filter_errors,
    mark_row_ends,
    mission_summary,
    row_side_metrics,
    stop_events,
    summarize_errors,
)
from vinerow.sim.world import CanopySpec, Face, World, WorldSpec, block_spec

__all__ = [
    "COMPARE_SUITE", "SCENARIOS", "Scenario", "block_faces", "build_pipeline", "get_scenario", "run_scenario",
    "scenario_plan",
]

@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    world: Callable[[int], WorldSpec]  # seed -> world
    camera: CameraConfig = field(default_factory=CameraConfig)
    controller: str = ControllerName.THESIS  # a name in pipeline.CONTROLLERS
    filter: str = FilterName.THESIS  # a name in pipeline.FILTERS
    start_along_m: float = 1.0
    max_time_s: float = 400.0
    mission: bool = False


GAPS_ROW0 = ((7.0, 8.0), (14.0, 16.0), (22.0, 24.5))


def _block(seed: int) -> WorldSpec:
    return block_spec(seed=seed, name="block")


def _block_gaps(seed: int) -> WorldSpec:
    """The 4-row block with a 1 m, a 2 m and a 3 m gap in every row (at different places)."""
    gaps = [[(6.0 + r, 7.0 + r), (12.0 + r, 14.0 + r), (19.0 + r, 22.0 + r)] for r in range(4)]
    return block_spec(seed=seed, gaps=gaps, name="block_gaps")


def _endurance(seed: int) -> WorldSpec:
    """4 rows of 250 m (2 km of row sides), a 1 m and a 2 m gap every 25 m in every row."""
    length = 250.0
    gaps = []
    for r in range(4):
        row = []
        for k in range(int(length // 25.0)):
            base = 25.0 * k + 3.0 * r
            row += [(base + 6.0, base + 7.0), (base + 16.0, base + 18.0)]
        gaps.append([g for g in row if g[1] < length - 1.0])
    return block_spec(seed=seed, length_m=length, gaps=gaps, name="endurance")


def _endurance_clean(seed: int) -> WorldSpec:
    """The endurance block without its gaps (same rows, length and seed): the reference for its lateral RMS."""
    spec = _endurance(seed)
    return replace(spec, name="endurance_clean", rows=tuple(replace(r, gaps=()) for r in spec.rows))


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("default", "follow row 0's left face to its end at 0.6 m, firm soil, tracking/cv", _block,
                 controller="tracking", filter="cv"),
        Scenario("straight", "straight 30 m row, clean canopy", lambda seed: block_spec(seed=seed, name="straight")),
        Scenario("curved", "rows bent sideways by 1.5 m over 30 m",
                 lambda seed: block_spec(seed=seed, curvature_m=1.5, name="curved")),
        Scenario("gaps", "missing vines: 1 m, 2 m and 2.5 m gaps in the followed row",
                 lambda seed: block_spec(seed=seed, gaps=[list(GAPS_ROW0)], name="gaps")),
        Scenario("noisy", "rough porous canopy, speckle and floating depth at the posts",
                 lambda seed: block_spec(seed=seed, canopy=CanopySpec(relief_m=0.04, porosity=0.2), name="noisy"),
                 camera=CameraConfig(speckle=0.002, post_float=0.3)),
        Scenario("dropouts", "30 % of the depth pixels dropped", lambda seed: block_spec(seed=seed, name="dropouts"),
                 camera=CameraConfig(dropout=0.3)),
        Scenario("sun", "sunlight: range and fill rate falling", lambda seed: block_spec(seed=seed, name="sun"),
                 camera=CameraConfig(sunlight=True)),
        Scenario("block", "the whole 4-row block, every row side, with row ends and headland turns", _block,
                 controller="tracking", filter="cv", start_along_m=0.0, max_time_s=900.0, mission=True),
        Scenario("block_gaps", "the whole block with 1 m, 2 m and 3 m gaps in every row: no gap may end a row",
                 _block_gaps, controller="tracking", filter="cv", start_along_m=0.0, max_time_s=1200.0,
                 mission=True),
        Scenario("endurance", "2 km of row sides (4 x 250 m) with 1 m and 2 m gaps and 30 % of the pixels dropped",
                 _endurance, camera=CameraConfig(dropout=0.3), controller="tracking", filter="cv",
                 start_along_m=0.0, max_time_s=6000.0, mission=True),
        Scenario("endurance_clean", "the endurance block (4 x 250 m) without gaps and without dropped pixels: "
                 "endurance's reference", _endurance_clean, controller="tracking", filter="cv",
                 start_along_m=0.0, max_time_s=6000.0, mission=True),
    )
}
COMPARE_SUITE = ("straight", "curved", "gaps", "noisy", "dropouts")


def _register_soil_scenarios() -> None:
    from vinerow.sim.scenarios.soil import SOIL_SCENARIOS  # soft-soil worlds (issue 6, docs/soft-soil.md)

    for name, description, world in SOIL_SCENARIOS:
        SCENARIOS[name] = Scenario(name, description, world)


_register_soil_scenarios()


def _random_world(seed: int) -> WorldSpec:
    from vinerow.sim.family import draw_vineyard  # issue 14: the world family (docs/world-format.md)

    return draw_vineyard(seed)


SCENARIOS["random"] = Scenario("random", "a vineyard drawn from the world family (vinerow.sim.family) by the seed: "
                               "follow row 0's left face", _random_world, controller="tracking", filter="cv")


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        known = ", ".join(SCENARIOS)
        raise ConfigError(f"unknown scenario {name!r}; known scenarios: {known}") from None


def build_pipeline(controller: str, filter_name: str, speed_mps: float | None, world: World,
                   rng: np.random.Generator, mission: bool = False, plan: BlockPlan | None = None) -> RowPipeline:
    """A RowPipeline for a controller and filter name (``pipeline.CONTROLLERS``, ``FILTERS``), at the world's distance.

    ``mission`` (or a controller that needs a map) runs the whole-block mission from ``plan``
    (None: :func:`scenario_plan`, the plan a user would write for the world); the world's faces stay here.
    """
    d_des = world.spec.follow.distance_m
    base = PipelineConfig()
    CONTROLLERS.check(controller)
    FILTERS.check(filter_name)
    thesis_c = replace(base.thesis_controller, d_des_m=d_des)
    tracking = replace(base.tracking, d_des_m=d_des)
    if speed_mps is not None:
        thesis_c = replace(thesis_c, straight_speed_mps=speed_mps)
        tracking = replace(tracking, speed_mps=speed_mps)
    if mission or CONTROLLERS.needs_map(controller):
        name = controller if CONTROLLERS.needs_map(controller) else ControllerName.MISSION
        config = PipelineConfig(filter=filter_name, thesis_controller=thesis_c, tracking=tracking, controller=name,
                                mission=_mission_config(plan if plan is not None else scenario_plan(world),
                                                        tracking))
    else:
        config = PipelineConfig(filter=filter_name, thesis_controller=thesis_c, tracking=tracking,
                                controller=controller)
    return RowPipeline(config, rng)


def scenario_plan(world: World) -> BlockPlan:
    """The plan a user would write for ``world`` (``plans.plan_from_world``: count, spacing, headland, no ends)."""
    from vinerow.sim.scenarios.plans import plan_from_world

    return plan_from_world(world, world.start_pose(along_m=0.0))


def block_faces(world: World, plan: BlockPlan | None = None) -> list[Face]:
    """The true canopy face of each of ``plan``'s row sides, in visiting order (the simulator's side only).

    For the built-in block and its derived plan (``plan=None``: :func:`scenario_plan`): row 0's left face
    forwards, row 1's right face backwards in the same alley, row 1's left face forwards, ..., the last row's
    left (outer) face, then row 0's right (outer) face, reached through the far headland.
    """
    from vinerow.sim.scenarios.plans import plan_faces

    return plan_faces(world, plan if plan is not None else scenario_plan(world), world.start_pose(along_m=0.0))


def _plan_faces(world: World, used: BlockPlan) -> tuple[list[Face], list[bool]]:
    """The true faces of the plan's sides and whether each is driven from its first point (simulator's side)."""
    from vinerow.sim.scenarios.plans import face_forward

    start = world.start_pose(along_m=0.0)
    faces = block_faces(world, used)
    planned = used.sides(world.spec.follow.distance_m)
    return faces, [face_forward(f, start, p.direction) for f, p in zip(faces, planned, strict=True)]


def _row_end_errors(result: SimResult, faces: list[Face], forward: list[bool], distance_m: float,
                    ends: Any) -> dict[int, float]:
    """Per side: (true progress along its face at the last sighting + ``beyond_m``) minus the face's length."""
    from vinerow.sim.metrics import face_errors

    out: dict[int, float] = {}
    t = np.asarray(result.t, dtype=np.float64)
    for end in ends:
        i = int(end.row_side)
        if not (0 <= i < len(faces)) or not len(t):
            continue
        stamp = float(getattr(end, "seen_stamp_s", math.nan))
        k = int(np.argmin(np.abs(t - stamp))) if math.isfinite(stamp) else len(t) - 1
        x, y, yaw = (np.asarray([getattr(result, a)[k]], dtype=np.float64) for a in ("x", "y", "yaw"))
        err = face_errors(faces[i], x, y, yaw, distance_m, forward[i])
        length = float(faces[i].s_m[-1])
        along = float(err.along_m[0])
        progress = along if forward[i] else length - along
        out[i] = progress + float(getattr(end, "beyond_m", 0.0)) - length
    return out


def _mission_config(plan: BlockPlan, tracking: TrackingConfig) -> MissionConfig:
    """The mission's settings from the plan only: it learns the rows' lines while it drives."""
    return MissionConfig(plan=plan, tracking=tracking)


def run_scenario(
    name: str = "default",
    seed: int = 0,
    controller: str | None = None,
    filter_name: str | None = None,
    speed_mps: float | None = None,
    world: World | None = None,
    camera: CameraConfig | None = None,
    max_time_s: float | None = None,
    full_frames: bool = False,
    progress: ProgressCallback | None = None,
    frame_hook: FrameHook | None = None,
    plan: BlockPlan | None = None,
    *,
    edit_pipeline: Callable[[PipelineConfig], PipelineConfig] | None = None,
    edit_loop: Callable[[LoopConfig], LoopConfig] | None = None,
) -> SimResult:
    """Build everything for a scenario (or a user's ``world``) and run the closed loop.

    ``plan``: a mission's block plan (None: the plan a user would write, :func:`scenario_plan`).

    The two keyword-only hooks change the configs this call builds before it
    runs them (what ``vinerow sweep`` does with its ``pipeline.*`` and
    ``loop.*`` fields): ``edit_pipeline`` gets the PipelineConfig built for
    the controller, filter, speed and the world's followed distance (with the
    mission's plan in a block scenario) and returns the one to run;
    ``edit_loop`` gets the LoopConfig (camera, time limit, ``full_frames``)
    and returns the one to run, whose geometry the robot and the arbiter use.
    The pipeline of an edited config gets the same seeded generator as the
    unedited one; without the hooks nothing is rebuilt.  The metrics'
    ``controller`` and ``filter`` labels stay the names this call resolved.
    """
    from vinerow.sim.robot import SimRobot, SimRobotConfig
    from vinerow.vehicle.arbiter import Arbiter

    sc = get_scenario(name)
    rng = np.random.default_rng(seed)
    w = world if world is not None else World.from_spec(sc.world(seed))
    mission = sc.mission or (controller is not None and CONTROLLERS.needs_map(controller))
    ctrl = controller if controller is not None and not CONTROLLERS.needs_map(controller) else sc.controller
    filt = filter_name or sc.filter
    used_plan = (plan if plan is not None else scenario_plan(w)) if mission else None
    pipeline = build_pipeline(ctrl, filt, speed_mps, w, np.random.default_rng([seed, 1]), mission=mission,
                              plan=used_plan)
    if edit_pipeline is not None:
        pipeline = RowPipeline(edit_pipeline(pipeline.config), np.random.default_rng([seed, 1]))
    start = w.start_pose(along_m=sc.start_along_m)
    cfg = LoopConfig(camera=camera or sc.camera, max_time_s=max_time_s or sc.max_time_s, full_frames=full_frames)
    if edit_loop is not None:
        cfg = edit_loop(cfg)
    robot = SimRobot(SimRobotConfig(geometry=cfg.geometry), start=start, rng=np.random.default_rng([seed, 2]))
    arbiter = Arbiter.autonomous(geometry=cfg.geometry)
    result = run_closed_loop(w, pipeline, arbiter, robot, rng, cfg, progress=progress, frame_hook=frame_hook,
                             clock=time.perf_counter, mission=mission)
    result.metrics["scenario"] = name
    result.metrics["seed"] = seed
    result.metrics["controller"] = ControllerName.MISSION if mission else ctrl
    result.metrics["filter"] = filt
    if mission:
        _mission_metrics(result, w, pipeline, plan)
    return result


def _mission_metrics(result: SimResult, world: World, pipeline: RowPipeline, plan: BlockPlan | None = None) -> None:
    """Per row side coverage, RMS, time, entry error and where its end was found; the mission's interventions.

    Per side (``metrics["row_sides"]``, :func:`vinerow.sim.metrics.row_side_metrics`
    and :func:`~vinerow.sim.metrics.mark_row_ends`): ``coverage``,
    ``lateral_error_rms_m``, ``lateral_error_max_m``, ``time_s``,
    ``entry_lateral_error_m`` (largest |lateral error| over the first 1.0 m
    driven on the side), ``row_end_error_m`` (declared end minus true end, NaN
    if none), ``false_row_end`` (declared > 1.0 m early) and
    ``row_end_located`` (within 0.25 m).  Top level
    (:func:`~vinerow.sim.metrics.mission_summary`): ``false_row_ends``,
    ``min_coverage``, ``max_row_end_error_m``, ``max_entry_lateral_error_m``,
    ``stops`` (every stop that is not "mission complete"), ``interventions``
    (collisions + false row ends + those stops) and ``interventions_by_kind``.

    ``metrics["plan"]``: the plan and its ``source`` (``"given"``, or
    ``"derived from the world"`` when ``plan`` is None: :func:`scenario_plan`).
    The sides are the plan's, met with the true
    faces (:func:`block_faces`).  A declared end is judged where the robot
    truly was when it last saw the face, plus the distance the mission put the
    end beyond that sighting (``RowEnd.beyond_m``), not in the mission's own
    odometry frame.
    """
    used = plan if plan is not None else scenario_plan(world)
    result.metrics["plan"] = {"source": "derived from the world" if plan is None else "given", **used.to_dict()}
    faces, forward = _plan_faces(world, used)
    per_side, lat, head = row_side_metrics(faces, forward, world.spec.follow.distance_m,
                                           result.t, result.x, result.y, result.yaw, result.extra["row_side"],
                                           result.extra["phase"])
    end_errors = _row_end_errors(result, faces, forward, world.spec.follow.distance_m,
                                 getattr(pipeline.controller, "row_ends", []))  # only the mission finds row ends
    per_side = mark_row_ends(per_side, end_errors)
    result.metrics["row_sides"] = per_side
    result.metrics["row_sides_done"] = sum(1 for s in per_side if s["coverage"] > 0)
    stops = stop_events(result.t, result.decision, result.reason, result.extra["cause"], result.extra["phase"],
                        result.extra["row_side"])
    result.metrics.update(mission_summary(per_side, len(result.collisions), stops, result.end_reason))
    # over the whole block the errors are against each side's own face, not the first one
    beside = np.isfinite(lat)
    result.metrics.update(summarize_errors(lat[beside], head[beside]))
    true_m = world.spec.follow.distance_m + lat
    result.metrics.update(filter_errors(result.t, result.measured_distance_m, result.filtered_distance_m,
                                        result.filtered_heading_deg, true_m, np.degrees(head), beside))
    result.metrics["followed_face"] = "all row sides"
    # issue 14: the footprint against the headland beyond the row ends (truth; the per-side entry_error_m comes
    # with row_side_metrics)
    from vinerow.sim.metrics import headland_excursion_m

    result.metrics["headland_excursion_m"] = headland_excursion_m(
        world.centerlines, world.spec.headland_m, result.x, result.y, result.yaw, LoopConfig().footprint_m)
