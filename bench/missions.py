"""Whole-block missions over many seeds, checked against the targets of issue 5.

    .venv/bin/python bench/missions.py --scenario block --seeds 0-19 --out block-missions
    .venv/bin/python bench/missions.py --scenario block --seeds 0,3,5 --out block-missions --baseline
    .venv/bin/python bench/missions.py --scenario endurance --seeds 0-1 --reference endurance_clean --out end
    .venv/bin/python bench/missions.py --scenario block --seeds 0-19 --out block-missions --table-only
    .venv/bin/python bench/missions.py --seeds 0-199 --out block-missions --scheduler tcp://10.1.2.3:8786

The runs are one ``vinerow sweep`` (``vinerow.sweep.run_sweep``, docs/sweep.md)
built in code: each seed is one Dask task running
``vinerow.sim.scenarios.run_scenario`` (what ``vinerow sim --scenario NAME
--seed N --json`` runs), on a LocalCluster of ``--workers`` processes (default:
the cores this process may use, as ``vinerow sweep``) or on the cluster of
``--scheduler``.  The folder ``--out`` is the sweep's: ``runs.jsonl`` (one
record per finished run, written as soon as it finishes), ``summary.json``,
``summary.html`` and the plots.  The batch is resumable: runs already in
runs.jsonl (same scenario, seed, controller, filter, speed, time limit) are not
rerun, so an interrupted batch continues where it stopped.  A run that raised
is recorded with its error (delete its line to rerun it).

``--baseline`` also runs the thesis chain (``--controller thesis --filter
none`` on the ``default`` scenario: row 0's left face) on the same seeds and
prints its lateral RMS and max beside the mission's.  ``--reference NAME``
runs another scenario on the same seeds as the lateral-RMS reference (for
``endurance``: ``endurance_clean``, the same block without gaps and dropped
pixels).  All roles are one sweep (one spec per role), so the workers never
wait between them.

At the end: a markdown table per seed and, per issue-5 target, PASS/FAIL with
the worst seed, then (stderr) the sweep's wall time and the runs' median wall,
CPU and simulated time.  Block targets (``block``, ``block_gaps`` and other missions):
every side's coverage >= 0.95, no collision, no false row end (an end
declared > 1 m early), every row end found and within 0.25 m, lateral error
on entering each side (its first metre) <= 0.10 m.  Endurance targets: zero
interventions (collisions + false row ends + stops other than "mission
complete", see ``vinerow.sim.metrics.mission_summary``) and lateral RMS at
most 0.01 m above the reference's on the same seed.  The issue asks for 20
seeds (block); fewer are flagged.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from vinerow.cli._common import positive_float, positive_int

ISSUE_SEEDS = 20
COVERAGE_MIN = 0.95
ROW_END_MAX_M = 0.25
ENTRY_MAX_M = 0.10
ENDURANCE_RMS_MARGIN_M = 0.01
BASELINE = {"scenario": "default", "controller": "thesis", "filter": "none"}
PARAM_FIELDS = ("scenario", "controller", "filter", "speed_mps", "max_time_s")  # a job's sweep parameters


# --- arguments ---------------------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``"0-19"``, ``"0,3,5"`` or ``"0-3,7"`` -> sorted unique seeds (argparse type)."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise argparse.ArgumentTypeError(f"empty item in seed list {text!r}")
        try:
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if lo > hi:
                    raise argparse.ArgumentTypeError(f"seed range {part!r} goes backwards")
                seeds.update(range(lo, hi + 1))
            else:
                seeds.add(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"bad seed list {text!r}: use non-negative integers like 0-19 or 0,3,5") from None
    if any(s < 0 for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds must be >= 0, got {text!r}")
    return sorted(seeds)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None,
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--scenario", default="block", help="mission scenario (default block)")
    p.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-19"), help="e.g. 0-19 or 0,3,5 (default 0-19)")
    p.add_argument("--workers", "--jobs", type=positive_int, default=None,
                   help="worker processes of the local Dask cluster (default: the cores, as vinerow sweep)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask scheduler's cluster instead of a local one")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="the sweep's folder: runs.jsonl, summary.json, summary.html (default missions_SCENARIO/)")
    p.add_argument("--controller", default=None, help="controller (default: the scenario's)")
    p.add_argument("--filter", default=None, help="filter (default: the scenario's)")
    p.add_argument("--speed", type=positive_float, default=None, help="forward speed m/s (default: the scenario's)")
    p.add_argument("--max-time", type=positive_float, default=None, help="simulated time limit s")
    p.add_argument("--baseline", action="store_true",
                   help="also run the thesis chain (default scenario, thesis controller, no filter) on the seeds")
    p.add_argument("--reference", default=None, metavar="SCENARIO",
                   help="also run this scenario on the seeds as the lateral-RMS reference (endurance_clean)")
    p.add_argument("--table-only", action="store_true", help="do not run anything: the table from --out")
    return p


# --- jobs and the results file -----------------------------------------------------------------------


def make_jobs(args: argparse.Namespace) -> list[dict[str, Any]]:
    jobs = []
    for seed in args.seeds:
        jobs.append({"role": "main", "scenario": args.scenario, "seed": seed, "controller": args.controller,
                     "filter": args.filter, "speed_mps": args.speed, "max_time_s": args.max_time})
    if args.reference:
        for seed in args.seeds:
            jobs.append({"role": "reference", "scenario": args.reference, "seed": seed,
                         "controller": args.controller, "filter": args.filter, "speed_mps": args.speed,
                         "max_time_s": args.max_time})
    if args.baseline:
        for seed in args.seeds:
            jobs.append({"role": "baseline", **BASELINE, "seed": seed, "speed_mps": None, "max_time_s": None})
    return jobs


def job_params(job: Mapping[str, Any]) -> dict[str, Any]:
    """A job's run parameters in the sweep (the fields it sets, and its seed): what identifies its record."""
    out = {k: job[k] for k in PARAM_FIELDS if job.get(k) is not None}
    out["seed"] = job["seed"]
    return out


def job_key(job: Mapping[str, Any]) -> str:
    """The sweep's run id of a job (``vinerow.sweep.run_id`` of its parameters)."""
    from vinerow.sweep import run_id

    return run_id(job_params(job))


def job_specs(jobs: Sequence[Mapping[str, Any]]) -> list[Any]:
    """One sweep spec per role (its fixed parameters over its seeds), in the order of the jobs."""
    from vinerow.sweep import parse_spec

    by_role: dict[str, list[Mapping[str, Any]]] = {}
    for job in jobs:
        by_role.setdefault(str(job["role"]), []).append(job)
    specs = []
    for members in by_role.values():
        fixed = {k: v for k, v in job_params(members[0]).items() if k != "seed"}
        specs.append(parse_spec({"seeds": [int(j["seed"]) for j in members], "parameters": fixed}))
    return specs


def load_records(out_dir: Path) -> dict[str, dict[str, Any]]:
    """The sweep's records in ``out_dir/runs.jsonl`` by run id, as ``{"metrics"|"error", "wall_s", "cpu_s"}``."""
    from vinerow.sweep.store import RUNS_FILE, read_records

    out: dict[str, dict[str, Any]] = {}
    for rec in read_records(out_dir / RUNS_FILE):
        entry: dict[str, Any] = {"wall_s": rec.get("wall_s"), "cpu_s": rec.get("cpu_s")}
        if rec.get("status") == "ok":
            entry["metrics"] = rec.get("metrics") or {}
        else:
            entry["error"] = str(rec.get("error"))
        out[str(rec["id"])] = entry
    return out


def _clock(s: float) -> str:
    m, sec = divmod(round(s), 60)
    h, m = divmod(m, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else f"{m}m{sec:02d}s"


def run_jobs(jobs: Sequence[Mapping[str, Any]], out_dir: Path, workers: int | None = None,
             scheduler: str | None = None) -> Any:
    """Run the jobs not yet in ``out_dir/runs.jsonl`` as one sweep; a line on stderr per finished run."""
    from vinerow.sweep import plan_sweep, run_sweep

    specs = job_specs(jobs)
    roles = {job_key(j): str(j["role"]) for j in jobs}
    plan = plan_sweep(specs, out_dir)  # checked, and the recorded runs counted, before any worker starts
    where = scheduler or f"{workers or 'one per core'} local worker(s)"
    print(f"{len(plan.todo)} run(s) to do, {len(plan.runs) - len(plan.todo)} already in {out_dir}; {where}",
          file=sys.stderr)
    started = time.perf_counter()
    done = 0

    def progress(rec: Mapping[str, Any]) -> None:
        nonlocal done
        done += 1
        p = rec["params"]
        what = rec["error"] if rec["status"] != "ok" else (rec["metrics"] or {}).get("end_reason")
        print(f"[{done}/{len(plan.todo)}] {roles.get(str(rec['id']), '?')} {p.get('scenario')} seed {p['seed']}: "
              f"{what} ({_clock(float(rec['wall_s'] or 0.0))}; elapsed {_clock(time.perf_counter() - started)})",
              file=sys.stderr, flush=True)

    return run_sweep(specs, out_dir, scheduler=scheduler, workers=workers, on_record=progress)


def timing(records: Iterable[Mapping[str, Any]]) -> str:
    """The runs' median wall, CPU and simulated time (what the sweep's wall time is made of)."""
    recs = [r for r in records if "metrics" in r]
    if not recs:
        return "no successful runs"
    med = lambda xs: statistics.median(xs) if xs else math.nan  # noqa: E731
    wall = med([float(r["wall_s"]) for r in recs if r.get("wall_s") is not None])
    cpu = med([float(r["cpu_s"]) for r in recs if r.get("cpu_s") is not None])
    sim = med([_num(r["metrics"].get("sim_time_s")) for r in recs])
    return (f"{len(recs)} run(s), per run (median): wall {wall:.1f} s, CPU {cpu:.1f} s, simulated {sim:.1f} s "
            f"({sim / cpu:.1f}x real time per core)")


# --- table and targets -------------------------------------------------------------------------------


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.{digits}f}"
    return str(v)


def _fmt_worst(v: float) -> str:
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "missing"  # a run without that value (a side never reached, an end never found)
    if math.isfinite(v) and v == int(v):
        return str(int(v))
    return _fmt(v)


def table(main: dict[int, dict[str, Any]], baseline: dict[int, dict[str, Any]] | None = None,
          reference: dict[int, dict[str, Any]] | None = None) -> str:
    """The markdown table: one row per seed (records by seed)."""
    head = ["seed", "end reason", "collisions", "sides done", "min coverage", "max abs row end err m",
            "max entry err m", "false row ends", "interventions", "lateral RMS m", "lateral max m"]
    if reference is not None:
        head += ["reference RMS m"]
    if baseline is not None:
        head += ["thesis RMS m", "thesis max m"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for seed in sorted(main):
        rec = main[seed]
        if "error" in rec:
            row = [str(seed), "error: " + rec["error"].replace("|", "/")] + [""] * (len(head) - 2)
        else:
            m = rec["metrics"]
            sides = m.get("row_sides") or []
            row = [str(seed), _fmt(m.get("end_reason")), _fmt(m.get("collisions")),
                   f"{m.get('row_sides_done', 0)}/{len(sides)}", _fmt(m.get("min_coverage")),
                   _fmt(m.get("max_row_end_error_m")), _fmt(m.get("max_entry_lateral_error_m")),
                   _fmt(m.get("false_row_ends")), _fmt(m.get("interventions")),
                   _fmt(m.get("lateral_error_rms_m"), 4), _fmt(m.get("lateral_error_max_m"))]
        for extra in (reference, baseline):
            if extra is None:
                continue
            r = extra.get(seed)
            em = r.get("metrics") if r else None
            row.append(_fmt(em.get("lateral_error_rms_m"), 4) if em else "-")
            if extra is baseline:
                row.append(_fmt(em.get("lateral_error_max_m")) if em else "-")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def _worst(items: Iterable[tuple[int, float]], larger_is_worse: bool = True) -> tuple[int | None, float]:
    best_seed, best = None, math.nan
    for seed, v in items:
        vv = v if math.isfinite(v) else (math.inf if larger_is_worse else -math.inf)
        if best_seed is None or (vv > best if larger_is_worse else vv < best):
            best_seed, best = seed, vv
    return best_seed, best


def _row_end_score(m: dict[str, Any]) -> float:
    """Largest |row end error| of a run, +inf when a side has no end found."""
    sides = m.get("row_sides") or []
    if not sides or m.get("row_ends_found", 0) < len(sides):
        return math.inf
    return _num(m.get("max_row_end_error_m"))


def targets(scenario: str, main: dict[int, dict[str, Any]],
            reference: dict[int, dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Per target: ``{"target", "pass", "worst_seed", "worst", "note"}``; a run that raised fails every target."""
    ok = {s: r["metrics"] for s, r in main.items() if "metrics" in r}
    errors = sorted(s for s, r in main.items() if "error" in r)
    checks: list[tuple[str, Callable[[dict[str, Any]], float], Callable[[float, int], bool], bool]] = []
    if scenario.startswith("endurance"):
        checks.append(("zero interventions", lambda m: _num(m.get("interventions")), lambda v, s: v == 0, True))
        if reference is not None:
            ref = {s: r["metrics"] for s, r in reference.items() if "metrics" in r}
            rows = []
            for s, m in ok.items():
                r = ref.get(s)
                d = _num(m.get("lateral_error_rms_m")) - _num(r.get("lateral_error_rms_m")) if r else math.nan
                rows.append((s, d))
            seed, worst = _worst(rows)
            passed = bool(rows) and not errors and all(math.isfinite(d) and d <= ENDURANCE_RMS_MARGIN_M
                                                      for _, d in rows)
            out = _check_all(ok, errors, checks)
            out.append({"target": f"lateral RMS - reference RMS <= {ENDURANCE_RMS_MARGIN_M} m", "pass": passed,
                        "worst_seed": seed, "worst": worst, "note": ""})
            return out
        out = _check_all(ok, errors, checks)
        out.append({"target": f"lateral RMS - reference RMS <= {ENDURANCE_RMS_MARGIN_M} m", "pass": None,
                    "worst_seed": None, "worst": math.nan,
                    "note": "not measured: run with --reference endurance_clean"})
        return out
    checks += [
        ("every side covered >= 95 %", lambda m: _num(m.get("min_coverage")), lambda v, s: v >= COVERAGE_MIN, False),
        ("no collisions", lambda m: _num(m.get("collisions")), lambda v, s: v == 0, True),
        ("no gap taken for a row end (false row ends)", lambda m: _num(m.get("false_row_ends")),
         lambda v, s: v == 0, True),
        (f"every row end found and within {ROW_END_MAX_M} m", _row_end_score, lambda v, s: v <= ROW_END_MAX_M, True),
        (f"entry lateral error <= {ENTRY_MAX_M} m", lambda m: _num(m.get("max_entry_lateral_error_m")),
         lambda v, s: v <= ENTRY_MAX_M, True),
    ]
    out = _check_all(ok, errors, checks)
    unfinished = sorted(s for s, m in ok.items() if not m.get("mission_complete"))
    out.append({"target": "(info) every run ended with the mission complete", "pass": not unfinished and not errors,
                "worst_seed": unfinished[0] if unfinished else None, "worst": math.nan,
                "note": "; ".join(f"seed {s}: {ok[s].get('end_reason')}" for s in unfinished)})
    return out


def _check_all(ok: dict[int, dict[str, Any]], errors: list[int],
               checks: Sequence[tuple[str, Callable[[dict[str, Any]], float], Callable[[float, int], bool], bool]],
               ) -> list[dict[str, Any]]:
    out = []
    for name, value, good, larger_is_worse in checks:
        rows = [(s, value(m)) for s, m in ok.items()]
        seed, worst = _worst(rows, larger_is_worse)
        passed = bool(rows) and not errors and all(math.isfinite(v) and good(v, s) for s, v in rows)
        note = f"runs that raised: seeds {errors}" if errors else ""
        if errors and seed is None:
            seed = errors[0]
        out.append({"target": name, "pass": passed, "worst_seed": seed, "worst": worst, "note": note})
    return out


def summary(scenario: str, seeds: Sequence[int], main: dict[int, dict[str, Any]],
            baseline: dict[int, dict[str, Any]] | None = None,
            reference: dict[int, dict[str, Any]] | None = None) -> str:
    lines = [f"## {scenario}: issue-5 targets over {len(main)} seed(s)"]
    missing = [s for s in seeds if s not in main]
    if missing:
        lines.append(f"(no result yet for seeds {missing})")
    if len(main) < ISSUE_SEEDS and not scenario.startswith("endurance"):
        lines.append(f"(the issue asks for {ISSUE_SEEDS} seeds; these are {len(main)}: a PASS here is partial)")
    lines.append("")
    lines.append("| target | result | worst seed | worst value | note |")
    lines.append("|---|---|---|---|---|")
    for t in targets(scenario, main, reference):
        res = "n/a" if t["pass"] is None else ("PASS" if t["pass"] else "FAIL")
        lines.append(f"| {t['target']} | {res} | {_fmt(t['worst_seed'])} | {_fmt_worst(t['worst'])} | {t['note']} |")
    if baseline is not None:
        pairs = [(_num(main[s]["metrics"].get("lateral_error_rms_m")), _num(b["metrics"].get("lateral_error_rms_m")))
                 for s, b in baseline.items() if "metrics" in b and s in main and "metrics" in main[s]]
        pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
        if pairs:
            ma = sum(a for a, _ in pairs) / len(pairs)
            mb = sum(b for _, b in pairs) / len(pairs)
            ratio = f"{mb / ma:.2f}" if ma > 0 else "inf"
            lines.append("")
            lines.append(f"lateral RMS, mean over {len(pairs)} seed(s): mission {ma:.4f} m, thesis chain "
                         f"(default scenario, thesis controller, no filter) {mb:.4f} m; thesis / mission = {ratio}")
    return "\n".join(lines)


def by_seed(records: Mapping[str, dict[str, Any]], template: dict[str, Any],
            seeds: Sequence[int]) -> dict[int, dict[str, Any]]:
    out = {}
    for s in seeds:
        rec = records.get(job_key({**template, "seed": s}))
        if rec is not None:
            out[s] = rec
    return out


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from vinerow.errors import VinerowError
    from vinerow.sim.scenarios import get_scenario

    out: Path = args.out or Path(f"missions_{args.scenario}")
    jobs = make_jobs(args)
    try:
        for name in (args.scenario, args.reference):
            if name:
                get_scenario(name)
        if not args.table_only:
            outcome = run_jobs(jobs, out, args.workers, args.scheduler)
            print(f"sweep: {outcome.ran} run(s) in {_clock(outcome.wall_s)}, {outcome.failed} failed; "
                  f"{outcome.summary_html}", file=sys.stderr)
    except VinerowError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: the finished runs are in the folder; rerun the same command to continue",
              file=sys.stderr)
        return 130
    records = load_records(out)
    main_t = {k: v for k, v in jobs[0].items() if k != "seed"} if jobs else {}
    main_recs = by_seed(records, main_t, args.seeds)
    base = None
    if args.baseline:
        base = by_seed(records, {"role": "baseline", **BASELINE, "speed_mps": None, "max_time_s": None}, args.seeds)
    ref = None
    if args.reference:
        ref = by_seed(records, {**main_t, "role": "reference", "scenario": args.reference}, args.seeds)
    print(table(main_recs, base, ref))
    print()
    print(summary(args.scenario, args.seeds, main_recs, base, ref))
    print(timing(main_recs.values()), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
