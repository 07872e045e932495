"""One in-process scenario over many seeds: per-jump outcomes, a table and JSON (``./kuavo run``).

ROS-free. Each seed is one :func:`~kuavo_bringup.jump_loop.run_jumps` of the scenario with
``seed`` replaced, so the sensor noise differs and everything else is the scenario file's
(and the command line's overrides). The seeds are independent runs, so they may run in
worker processes; each run is deterministic, so the result of a seed does not depend on
how many workers there are. ``./kuavo run`` records each seed's bag
(``runs/<stamp>-run-<scenario>/seed-<N>/bag``, for ``./kuavo review``) and the table and JSON
beside them.

Per jump it reports what the tests and docs/closed_loop.md measure: landed (the issue's
definition, :mod:`kuavo_bringup.outcome`), no fall, the torso's peak tilt from takeoff,
the CoM's rise and distance, the foot clearance, the pitch momentum about the CoM at
takeoff (ground truth, ``JumpTrace.k_W``) and the torso's pitch at takeoff and touchdown
(``JumpTrace.pitch_deg``), each beside the plan's.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from kuavo_bringup.jump_loop import JumpScenario, check_scenario, run_jumps, standing_still
from kuavo_bringup.scenarios import load_scenario
from kuavo_description.model import pitch_deg

OVERRIDE_FIELDS = {
    "ik": "cmik_overrides",
    "wbc": "wbc_overrides",
    "landing": "landing_overrides",
    "mpc": "mpc_overrides",
    "estimator": "estimator_overrides",
    "sim": "sim_overrides",
}
"""``--set-<part>`` of ``./kuavo run`` → the JumpScenario field it adds to."""


@dataclasses.dataclass(frozen=True)
class JumpOutcome:
    """One jump of one seed (heights and distances in m, angles in degrees, momentum in N·m·s).

    Pitches are the torso's ground-truth Z-Y-X Euler pitch (+: leaning toward +x) at the
    measured takeoff and touchdown, and the plan's at its takeoff and touchdown knots.
    """

    name: str
    landed: bool
    no_fall: bool
    peak_tilt_deg: float  # NaN: never took off
    com_rise: float  # CoM apex above its estimated height when the jump started
    foot_clearance: float
    distance: float  # CoM x over the jump's cycle
    takeoff_pitch_momentum: float  # ground truth, about the CoM; NaN: never took off
    plan_takeoff_pitch_momentum: float  # the plan's at its takeoff knot
    takeoff_pitch_deg: float  # NaN: never took off
    plan_takeoff_pitch_deg: float
    touchdown_pitch_deg: float  # NaN: never touched down
    plan_touchdown_pitch_deg: float


@dataclasses.dataclass(frozen=True)
class SeedResult:
    seed: int
    jumps: tuple[JumpOutcome, ...]  # every jump of the scenario; one never started: not landed, NaN values
    fallen: bool
    standing_still: bool
    sim_time: float  # [s]
    wall_time: float  # [s]

    @property
    def landed_in_a_row(self) -> int:
        """How many jumps land before the first that does not."""
        n = 0
        for jump in self.jumps:
            if not jump.landed:
                break
            n += 1
        return n


def scenario_with(name: str, overrides: dict | None = None, parts: dict[str, dict] | None = None) -> JumpScenario:
    """Scenario ``name`` (or a YAML path) with ``overrides`` (JumpScenario fields) and ``parts``
    (``{"ik": {...}, ...}``, see :data:`OVERRIDE_FIELDS`) merged over the file's own override
    dicts; checked with :func:`~kuavo_bringup.jump_loop.check_scenario` before anything runs.

    Raises:
        FileNotFoundError: no such scenario.
        kuavo_description.typed_config.ConfigError: an unknown field or a bad value.
    """
    from kuavo_description.typed_config import ConfigError, from_dict

    base = load_scenario(name).scenario
    fields = {f.name for f in dataclasses.fields(JumpScenario)}
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ConfigError(f"unknown scenario field(s) {unknown}; known: {sorted(fields)}")
    changes = {}
    for key, value in overrides.items():
        if key == "disturbances":
            raise ConfigError("disturbances come from the scenario file; write a scenario YAML to change them")
        if key == "duration":  # the one field whose default is None
            if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise ConfigError(f"scenario.duration must be a number of seconds or null, got {value!r}")
            changes[key] = None if value is None else float(value)
            continue
        old = getattr(base, key)
        if isinstance(old, tuple) and not isinstance(value, list | tuple):
            raise ConfigError(f"scenario.{key} is a list (e.g. {key}=[{', '.join(map(str, old))}]), got {value!r}")
        checked = getattr(from_dict(JumpScenario, {key: value}, "scenario."), key)  # the field's type
        changes[key] = {**old, **checked} if isinstance(old, dict) else checked
    for part, values in (parts or {}).items():
        if part not in OVERRIDE_FIELDS:
            raise ConfigError(f"unknown part {part!r}; known: {sorted(OVERRIDE_FIELDS)}")
        key = OVERRIDE_FIELDS[part]
        changes[key] = {**changes.get(key, getattr(base, key)), **values}
    scenario = dataclasses.replace(base, **changes)
    check_scenario(scenario)
    return scenario


def run_seed(scenario: JumpScenario, seed: int, library_dir: str | None = None, out: Path | None = None) -> SeedResult:
    """Run ``scenario`` with ``seed``; the library from ``library_dir`` (None: the installed one).
    ``out``: record the run's bag in ``out/seed-<seed>/bag`` (for ``./kuavo review``)."""
    from cdm_planner.library import TrajectoryLibrary

    library = TrajectoryLibrary.load(Path(library_dir)) if library_dir else TrajectoryLibrary.load()
    started = time.perf_counter()
    bag = None if out is None else Path(out) / f"seed-{seed}" / "bag"
    trace = run_jumps(dataclasses.replace(scenario, seed=seed), library=library, bag=bag)
    wall = time.perf_counter() - started

    def at(t_event: float | None, series: np.ndarray) -> float:
        """``series`` at the first tick at or after ``t_event`` (NaN: no such event)."""
        if t_event is None:
            return math.nan
        return float(series[min(np.searchsorted(trace.t, t_event), len(trace.t) - 1)])

    outcomes = []
    for n, name in enumerate(scenario.jumps):
        plan = library.trajectory(name)
        plan_momentum = float(plan.h[plan.spec.takeoff_knot, 1])
        plan_pitch = pitch_deg(plan.q[[plan.spec.takeoff_knot, plan.spec.touchdown_knot], 3:7])
        if n >= len(trace.jumps):
            nan = math.nan
            outcomes.append(
                JumpOutcome(
                    name, False, False, nan, nan, nan, nan, nan, plan_momentum, nan, plan_pitch[0], nan, plan_pitch[1]
                )
            )
            continue
        record = trace.jumps[n]

        outcomes.append(
            JumpOutcome(
                name=record.name,
                landed=bool(record.landed),
                no_fall=bool(record.no_fall),
                peak_tilt_deg=float(record.peak_tilt),
                com_rise=float(record.com_apex - record.com_height_before),
                foot_clearance=float(record.foot_clearance),
                distance=float(record.distance),
                takeoff_pitch_momentum=at(record.takeoff, trace.k_W[:, 1]),
                plan_takeoff_pitch_momentum=plan_momentum,
                takeoff_pitch_deg=at(record.takeoff, trace.pitch_deg),
                plan_takeoff_pitch_deg=float(plan_pitch[0]),
                touchdown_pitch_deg=at(record.touchdown, trace.pitch_deg),
                plan_touchdown_pitch_deg=float(plan_pitch[1]),
            )
        )
    return SeedResult(
        seed=seed,
        jumps=tuple(outcomes),
        fallen=bool(trace.fallen),
        standing_still=bool(not trace.fallen and standing_still(trace)),
        sim_time=float(trace.t[-1]),
        wall_time=wall,
    )


def run_seeds(
    scenario: JumpScenario,
    seeds: Sequence[int],
    library_dir: str | None = None,
    workers: int = 1,
    log=None,
    out: Path | None = None,
) -> list[SeedResult]:
    """:func:`run_seed` for each seed, in ``workers`` processes (1: in this one); in seed order.
    ``log(result)`` is called as each finishes; ``out``: a bag per seed there (:func:`run_seed`)."""
    if workers <= 1 or len(seeds) <= 1:
        results = []
        for seed in seeds:
            results.append(run_seed(scenario, seed, library_dir, out))
            if log is not None:
                log(results[-1])
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_seed, scenario, seed, library_dir, out) for seed in seeds]
        results = []
        for future in futures:
            results.append(future.result())
            if log is not None:
                log(results[-1])
    return results


def _mark(jump: JumpOutcome) -> str:
    if math.isnan(jump.peak_tilt_deg):
        return "-"
    return f"{'L' if jump.landed else ('n' if jump.no_fall else 'F')}{jump.peak_tilt_deg:.1f}"


def seed_line(result: SeedResult) -> str:
    """One seed: landed in a row, counts, and each jump's mark and peak tilt (L landed, n no
    fall but not landed, F fell, - never took off)."""
    n = len(result.jumps)
    return (
        f"seed {result.seed:3d}: {result.landed_in_a_row:2d} in a row, {sum(j.landed for j in result.jumps):2d}/{n} "
        f"landed, {sum(j.no_fall for j in result.jumps):2d}/{n} no fall, "
        f"{'fell' if result.fallen else ('standing still' if result.standing_still else 'up, moving')} | "
        + " ".join(_mark(j) for j in result.jumps)
        + f"  ({result.wall_time:.0f} s, RTF {result.sim_time / max(result.wall_time, 1e-9):.2f})"
    )


def summary_table(results: Sequence[SeedResult]) -> str:
    """Per jump over the seeds: landed / no fall counts, peak tilt range, CoM rise, distance,
    and the medians of the takeoff pitch momentum and the takeoff and touchdown torso pitch,
    each against the plan's."""
    if not results:
        return "(no seeds)"
    rows = [
        "| # | jump | landed | no fall | peak tilt [deg] | CoM rise [m] | distance [m] | takeoff L_y (plan) [N·m·s] "
        "| pitch at takeoff (plan) [deg] | at touchdown (plan) [deg] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def span(values, fmt):
        values = [v for v in values if np.isfinite(v)]
        if not values:
            return "–"
        lo, hi = f"{min(values):{fmt}}", f"{max(values):{fmt}}"
        return lo if lo == hi else f"{lo} to {hi}"

    def median(values, fmt):
        values = [v for v in values if np.isfinite(v)]
        return f"{np.median(values):{fmt}}" if values else "–"

    for n, first in enumerate(results[0].jumps):
        jumps = [r.jumps[n] for r in results]
        rows.append(
            f"| {n + 1} | {first.name} | {sum(j.landed for j in jumps)}/{len(jumps)} | "
            f"{sum(j.no_fall for j in jumps)}/{len(jumps)} | {span([j.peak_tilt_deg for j in jumps], '.1f')} | "
            f"{span([j.com_rise for j in jumps], '.3f')} | {span([j.distance for j in jumps], '.2f')} | "
            f"{median([j.takeoff_pitch_momentum for j in jumps], '+.2f')} ({first.plan_takeoff_pitch_momentum:+.2f}) | "
            f"{median([j.takeoff_pitch_deg for j in jumps], '+.1f')} ({first.plan_takeoff_pitch_deg:+.1f}) | "
            f"{median([j.touchdown_pitch_deg for j in jumps], '+.1f')} ({first.plan_touchdown_pitch_deg:+.1f}) |"
        )
    every = [r.seed for r in results if all(j.landed for j in r.jumps) and not r.fallen]
    rows.append("")
    rows.append(
        f"all {len(results[0].jumps)} landed: {len(every)} of {len(results)} seeds"
        + (f" ({', '.join(map(str, every))})" if every else "")
        + f"; no fall: {sum(not r.fallen for r in results)} of {len(results)}; "
        f"standing still at the end: {sum(r.standing_still for r in results)} of {len(results)}"
    )
    return "\n".join(rows)


def to_json(name: str, scenario: JumpScenario, results: Sequence[SeedResult], library_dir: str | None) -> dict:
    """The run's record: the scenario as run (its overrides), the library, every seed's jumps."""

    def finite(x):
        return x if not isinstance(x, float) or math.isfinite(x) else None

    return {
        "scenario": name,
        "library": library_dir,
        "jumps": list(scenario.jumps),
        "noise": scenario.noise,
        "inertia_model": scenario.inertia_model,
        "overrides": {f: getattr(scenario, f) for f in OVERRIDE_FIELDS.values() if getattr(scenario, f)},
        "seeds": [
            {
                "seed": r.seed,
                "landed_in_a_row": r.landed_in_a_row,
                "fallen": r.fallen,
                "standing_still": r.standing_still,
                "sim_time_s": r.sim_time,
                "wall_time_s": r.wall_time,
                "jumps": [{k: finite(v) for k, v in dataclasses.asdict(j).items()} for j in r.jumps],
            }
            for r in results
        ],
    }


def parse_seeds(items: Sequence[str]) -> list[int]:
    """``["0-3", "7"]`` -> ``[0, 1, 2, 3, 7]`` (ranges inclusive, order kept, repeats dropped)."""
    seeds: list[int] = []
    for item in items:
        lo, sep, hi = item.partition("-")
        try:
            values = range(int(lo), int(hi) + 1) if sep else [int(item)]
        except ValueError:
            raise ValueError(f"a seed is an integer or a range like 0-7, got {item!r}") from None
        if sep and int(hi) < int(lo):
            raise ValueError(f"empty seed range {item!r}")
        seeds += [s for s in values if s not in seeds]
    return seeds


def main(argv: list[str] | None = None) -> int:
    """``./kuavo run SCENARIO``: the scenario in-process over seeds; table, JSON."""
    import argparse
    import json

    from cdm_planner.library import LibraryError, TrajectoryLibrary
    from kuavo_bringup.scenarios import available
    from kuavo_description.typed_config import parse_assignments

    parser = argparse.ArgumentParser(
        prog="kuavo run",
        description="Run a jumping scenario in-process (no ROS) over several seeds and report every jump.",
    )
    parser.add_argument("scenario", help=f"a scenario name ({', '.join(available())}) or a YAML file")
    parser.add_argument("--seeds", nargs="+", default=["0"], metavar="SEED", help="seeds or ranges (0-7); default 0")
    parser.add_argument("--library", default=None, metavar="DIR", help="a trajectory library directory "
                        "(e.g. from ./kuavo plan-library --out DIR); default: the installed one")  # fmt: skip
    parser.add_argument("--jumps", nargs="+", default=None, metavar="ENTRY", help="library entries to jump instead")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a JumpScenario field (e.g. noise=false, inertia_model=srbm); repeatable")  # fmt: skip
    for part, field in OVERRIDE_FIELDS.items():
        parser.add_argument(f"--set-{part}", action="append", default=[], metavar="FIELD=VALUE",
                            help=f"added to the scenario's {field} (e.g. --set-ik stance_feet=held)"
                            if part == "ik" else f"added to the scenario's {field}")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2: this machine's cores)")
    parser.add_argument("--json", type=Path, default=None, help="also write every seed's jumps to this file")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="runs/<stamp>-run-<scenario>/ goes here")
    parser.add_argument("--no-record", action="store_true", help="no bags, no run folder (a quicker sweep)")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        overrides = parse_assignments(args.set)
        if args.jumps is not None:
            overrides["jumps"] = tuple(args.jumps)
        parts = {part: parse_assignments(getattr(args, f"set_{part}")) for part in OVERRIDE_FIELDS}
        scenario = scenario_with(args.scenario, overrides, {k: v for k, v in parts.items() if v})
        library = TrajectoryLibrary.load(Path(args.library)) if args.library else TrajectoryLibrary.load()
        missing = [name for name in scenario.jumps if name not in library.names]
        if missing:
            from cdm_planner.jumps import EXTRAS

            sets = sorted({key for key, specs in EXTRAS.items() for spec in specs if spec.name in missing})
            hint = (
                f" (solve them with ./kuavo plan-library --out DIR --extras {' '.join(sets)} on a copy of the library,"
                " then pass --library DIR)"
                if sets
                else ""
            )
            raise ValueError(
                f"no library entry {', '.join(missing)} in {library.directory}; it has {library.names}{hint}"
            )
    except (ValueError, FileNotFoundError, LibraryError) as exc:  # ConfigError is a ValueError
        parser.error(str(exc))
    changed = {f: getattr(scenario, f) for f in OVERRIDE_FIELDS.values() if getattr(scenario, f)}
    print(
        f"[run] {args.scenario}: {len(scenario.jumps)} jump(s), noise {'on' if scenario.noise else 'off'}, "
        f"{scenario.inertia_model.upper()}-MPC, seeds {', '.join(map(str, seeds))}, {args.workers} worker(s)"
        + (f"; {changed}" if changed else "")
        + (f"; library {args.library}" if args.library else ""),
        flush=True,
    )
    folder = None
    if not args.no_record:
        from datetime import datetime

        folder = args.out / f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-run-{Path(args.scenario).stem}"
        folder.mkdir(parents=True, exist_ok=True)
    results = run_seeds(
        scenario,
        seeds,
        args.library,
        args.workers,
        log=lambda r: print("[run] " + seed_line(r), flush=True),
        out=folder,
    )
    table = summary_table(results)
    print(table)
    record = json.dumps(to_json(args.scenario, scenario, results, args.library), indent=2) + "\n"
    for path in [p for p in (args.json, folder and folder / "summary.json") if p is not None]:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(record)
    if folder is not None:
        (folder / "summary.md").write_text(table + "\n")
        print(f"[run] bags, summary.json and summary.md in {folder} (plots: ./kuavo review {folder})")
    elif args.json:
        print(f"[run] wrote {args.json}")
    return 0
