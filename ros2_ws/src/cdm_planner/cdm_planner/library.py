"""The trajectory library (Sec. IV-C): generated offline, stored as versioned data files, looked up at run time.

ROS-free. ``./kuavo plan-library`` solves every jump of :data:`cdm_planner.jumps.LIBRARY`
from IPOPT's cold start and writes, into ``cdm_planner/library/`` of the source tree
(installed to ``share/cdm_planner/library``):

* ``<name>.npz``: the solution's arrays over the knots (t, q, v, r, ṙ, r̈, h, ḣ, ρ, β, f,
  stance) and IPOPT's constraint multipliers (for warm starts);
* ``<name>.png``: CoM, momentum, forces, joint torques and the contact schedule;
* ``index.yaml``: format version, the fingerprint of the model and planner
  configuration the library was solved with, and per entry its spec, the file's
  SHA-256, the solver statistics, the Pinocchio joint-torque check
  (:mod:`cdm_planner.joint_torques`) and the jump's measured targets.

:meth:`TrajectoryLibrary.load` refuses a library whose format, files or
fingerprint do not match, so a stale library is an error, not a silent
wrong warm start.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cdm_planner.joint_torques import inverse_dynamics_torques
from cdm_planner.jumps import EXTRAS, LIBRARY, JumpSpec
from cdm_planner.kinodynamic import (
    GRAVITY,
    NLP_REVISION,
    KinodynamicPlanner,
    PlannerConfig,
    Trajectory,
    solve_chained,
)
from cdm_planner.verification import verify
from kuavo_description.model import urdf_path
from kuavo_description.typed_config import load_yaml

FORMAT_VERSION = 1
PACKAGE_NAME = "cdm_planner"
INDEX_FILE = "index.yaml"
_ARRAYS = ("t", "q", "v", "r", "rd", "rdd", "h", "hd", "rho", "beta", "f", "stance")


class LibraryError(RuntimeError):
    """The library is missing, malformed or was generated for another model or planner configuration."""


def source_library_dir() -> Path:
    """``cdm_planner/library`` in the source tree (where ``./kuavo plan-library`` writes)."""
    return Path(__file__).resolve().parents[1] / "library"


def library_dir() -> Path:
    """The installed ``share/cdm_planner/library`` when the workspace is built and sourced, else the source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            share = Path(get_package_share_directory(PACKAGE_NAME)) / "library"
            if (share / INDEX_FILE).exists():
                return share
        except (PackageNotFoundError, OSError):
            pass
    except ImportError:
        pass
    return source_library_dir()


ITERATION_CAPS = ("max_iter", "warm_max_iter")
"""Planner options a converged solution does not depend on (left out of the fingerprint)."""


def fingerprint(config: PlannerConfig) -> str:
    """SHA-256 over what a stored solution depends on: format version, the NLP's revision, URDF and
    planner configuration (without the iteration caps)."""
    digest = hashlib.sha256()
    digest.update(f"format={FORMAT_VERSION}\n".encode())
    digest.update(f"nlp={NLP_REVISION}\n".encode())
    digest.update(urdf_path().read_bytes())
    fields = {k: v for k, v in dataclasses.asdict(config).items() if k not in ITERATION_CAPS}
    digest.update(json.dumps(fields, sort_keys=True).encode())
    return digest.hexdigest()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def save_trajectory(trajectory: Trajectory, path: Path) -> None:
    arrays = {name: getattr(trajectory, name) for name in _ARRAYS}
    if trajectory.multipliers is not None:
        arrays["multipliers"] = trajectory.multipliers
    with path.open("wb") as stream:
        np.savez(stream, **arrays)


def load_trajectory(path: Path, spec: JumpSpec, stats: dict | None = None) -> Trajectory:
    with np.load(path) as data:
        arrays = {name: np.array(data[name]) for name in _ARRAYS}
        multipliers = np.array(data["multipliers"]) if "multipliers" in data else None
    if arrays["t"].shape != (spec.n_intervals + 1,):
        raise LibraryError(f"{path}: {arrays['t'].shape[0]} knots, the spec {spec.name} has {spec.n_intervals + 1}")
    return Trajectory(spec=spec, **arrays, stats=dict(stats or {}), multipliers=multipliers)


def jump_targets(trajectory: Trajectory) -> dict[str, float]:
    """What the jump achieves: takeoff velocity, ballistic CoM apex rise, foot clearance, distances [m, m/s]."""
    k = trajectory.spec.takeoff_knot
    r, rd = trajectory.r, trajectory.rd
    flight = ~trajectory.stance
    clearance = trajectory.rho[flight][..., 2].min(axis=1).max() if flight.any() else 0.0
    return {
        "takeoff_velocity_x": float(rd[k, 0]),
        "takeoff_velocity_z": float(rd[k, 2]),
        "apex_rise": float(r[k, 2] - r[0, 2] + max(rd[k, 2], 0.0) ** 2 / (2 * GRAVITY)),
        "peak_com_rise": float(r[:, 2].max() - r[0, 2]),
        "foot_clearance": float(clearance),  # highest knot at which all four contact points are above ground
        "flight_distance": float(r[trajectory.spec.touchdown_knot, 0] - r[k, 0]),
        "final_x": float(r[-1, 0] - r[0, 0]),
    }


@dataclass(frozen=True)
class LibraryEntry:
    """One row of ``index.yaml``."""

    spec: JumpSpec
    file: str
    sha256: str
    solver: dict
    torque_peak_ratio: dict[str, float]
    targets: dict[str, float]


class TrajectoryLibrary:
    """The stored library, checked against the running model and planner configuration."""

    def __init__(self, directory: Path, entries: tuple[LibraryEntry, ...], index: dict) -> None:
        self.directory = directory
        self.entries = entries
        self.index = index
        self._cache: dict[str, Trajectory] = {}

    @classmethod
    def load(cls, directory: Path | None = None, config: PlannerConfig | None = None) -> TrajectoryLibrary:
        """Read ``index.yaml`` and check format, files and fingerprint.

        Raises:
            LibraryError: missing or mismatched; the message says how to regenerate.
        """
        directory = Path(directory or library_dir())
        index_path = directory / INDEX_FILE
        regenerate = "regenerate it with ./kuavo plan-library"
        if not index_path.exists():
            raise LibraryError(f"no trajectory library at {directory}; {regenerate}")
        index = load_yaml(index_path.read_text())
        if not isinstance(index, dict) or index.get("format_version") != FORMAT_VERSION:
            raise LibraryError(
                f"{index_path}: format version {index.get('format_version') if isinstance(index, dict) else None}, "
                f"this code reads {FORMAT_VERSION}; {regenerate}"
            )
        expected = fingerprint(config or PlannerConfig())
        if index.get("fingerprint") != expected:
            raise LibraryError(
                f"{index_path} was solved for another model or planner configuration "
                f"(fingerprint {str(index.get('fingerprint'))[:12]}…, now {expected[:12]}…); {regenerate}"
            )
        entries = []
        for raw in index.get("entries", []):
            path = directory / raw["file"]
            if not path.exists() or _sha256(path) != raw["sha256"]:
                raise LibraryError(f"{path} is missing or does not match its SHA-256 in {INDEX_FILE}; {regenerate}")
            entries.append(
                LibraryEntry(
                    spec=JumpSpec(**raw["spec"]),
                    file=raw["file"],
                    sha256=raw["sha256"],
                    solver=dict(raw["solver"]),
                    torque_peak_ratio=dict(raw["torque_peak_ratio"]),
                    targets=dict(raw["targets"]),
                )
            )
        if not entries:
            raise LibraryError(f"{index_path} lists no entries; {regenerate}")
        return cls(directory, tuple(entries), index)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.spec.name for e in self.entries)

    def entry(self, name: str) -> LibraryEntry:
        for e in self.entries:
            if e.spec.name == name:
                return e
        raise KeyError(f"no library entry {name!r}; entries: {', '.join(self.names)}")

    def trajectory(self, name: str) -> Trajectory:
        """The stored solution of entry ``name`` (loaded once)."""
        if name not in self._cache:
            e = self.entry(name)
            self._cache[name] = load_trajectory(self.directory / e.file, e.spec, stats=e.solver)
        return self._cache[name]

    def nearest(self, spec: JumpSpec) -> LibraryEntry:
        """The entry of :func:`nearest_spec` among the library's."""
        return self.entry(nearest_spec([e.spec for e in self.entries], spec).name)


def nearest_spec(specs: Sequence[JumpSpec], spec: JumpSpec) -> JumpSpec:
    """The one of ``specs`` with the same kind of jump as ``spec`` (apex target or not, the same
    ``start_from``) and the closest takeoff velocity, then the closest apex rise (ties: the
    first listed). Raises :class:`LibraryError` if none is of that kind."""
    same_kind = [
        s for s in specs if (s.apex_rise is None) == (spec.apex_rise is None) and s.start_from == spec.start_from
    ]
    if not same_kind:
        raise LibraryError(f"the library has no entry of the kind of {spec.name}")
    return min(
        same_kind,
        key=lambda s: (
            abs(s.takeoff_velocity_x - spec.takeoff_velocity_x),
            abs((s.apex_rise or 0.0) - (spec.apex_rise or 0.0)),
        ),
    )


def generate(
    specs: tuple[JumpSpec, ...] = LIBRARY,
    directory: Path | None = None,
    planner: KinodynamicPlanner | None = None,
    plots: bool = True,
    log=print,
    only: tuple[str, ...] | None = None,
) -> Path:
    """Solve ``specs`` from a cold start, write arrays, plots and ``index.yaml``; return the index path.

    ``only``: re-solve just these entries and keep the others of the library in ``directory``
    as they are (files and index rows), which must match the planner configuration and the
    specs.

    Raises:
        cdm_planner.kinodynamic.PlanningFailed: an entry did not converge (nothing is written then).
        LibraryError: ``only`` names an unknown entry, or a kept entry is stale.
    """
    directory = Path(directory or source_library_dir())
    planner = planner or KinodynamicPlanner()
    names = [s.name for s in specs]
    for spec in specs:  # checked before any solve
        if spec.start_from is not None and spec.start_from not in names[: names.index(spec.name)]:
            raise LibraryError(
                f"{spec.name} starts from {spec.start_from}, which must be a library entry listed before it"
            )
        before = {s.name: s for s in specs[: names.index(spec.name)]}
        if spec.guess_from is not None and (spec.guess_from not in before or before[spec.guess_from].start_from):
            raise LibraryError(
                f"{spec.name} is seeded with {spec.guess_from}, which must be a jump from standing listed before it"
            )
    kept: dict[str, dict] = {}
    if only is not None:
        unknown = sorted(set(only) - {spec.name for spec in specs})
        if unknown:
            raise LibraryError(f"no library jump named {', '.join(unknown)}; jumps: {', '.join(s.name for s in specs)}")
        existing = TrajectoryLibrary.load(directory, planner.config)
        rows = {row["spec"]["name"]: row for row in existing.index["entries"]}
        for spec in specs:
            if spec.name in only:
                continue
            if spec.name not in rows or JumpSpec(**rows[spec.name]["spec"]) != spec:
                raise LibraryError(
                    f"{spec.name} in {directory} is missing or was solved for another spec; re-solve it too"
                )
            kept[spec.name] = rows[spec.name] | {"spec": dataclasses.asdict(spec)}
        for spec in specs:  # a kept chained entry solved from the touchdown of a re-solved one would be stale
            if spec.name in kept and spec.start_from is not None and spec.start_from not in kept:
                raise LibraryError(f"{spec.name} starts from {spec.start_from}, which is re-solved: re-solve it too")
            if spec.name in kept and spec.guess_from is not None and spec.guess_from not in kept:
                raise LibraryError(f"{spec.name} is seeded with {spec.guess_from}, which is re-solved: re-solve it too")
    solved, by_name = [], {}
    for spec in specs:
        if spec.name in kept:
            log(f"keeping {spec.name}")
            continue
        log(f"solving {spec.name} …")
        if spec.start_from is None and spec.guess_from is None:
            trajectory = planner.solve(spec)
        elif spec.start_from is None:
            trajectory = planner.solve(spec, initial_guess=_entry(spec.guess_from, by_name, directory, kept), cold=True)
        else:
            trajectory = _solve_chained(planner, spec, specs, by_name, directory, kept)
        by_name[spec.name] = trajectory
        torques = inverse_dynamics_torques(planner.kuavo, trajectory.q, trajectory.v, trajectory.f, spec.dt)
        s = trajectory.stats
        log(
            f"  {s['status']} in {s['iterations']} iterations, {s['wall_time_s']:.1f} s; "
            f"peak |τ|/τ_max {torques.peak_ratio.max():.2f}"
        )
        solved.append((trajectory, torques))
    directory.mkdir(parents=True, exist_ok=True)
    entries = {}
    for trajectory, torques in solved:
        spec = trajectory.spec
        path = directory / f"{spec.name}.npz"
        save_trajectory(trajectory, path)
        if plots:
            from cdm_planner.library_plots import plot_trajectory

            plot_trajectory(trajectory, torques, directory / f"{spec.name}.png")
        s = trajectory.stats
        entries[spec.name] = {
            "spec": dataclasses.asdict(spec),
            "file": path.name,
            "sha256": _sha256(path),
            "solver": {
                "status": s["status"],
                "iterations": int(s["iterations"]),
                "wall_time_s": round(float(s["wall_time_s"]), 3),
                "cost": float(s["cost"]),
            },
            "torque_peak_ratio": torques.summary(),
            "verification": verify(trajectory, planner.kuavo, planner.config).as_dict(),
            "base_wrench_max": [round(float(x), 3) for x in np.abs(torques.base_wrench).max(axis=0)],
            "targets": {k: round(v, 6) for k, v in jump_targets(trajectory).items()},
        }
    entries |= kept
    index = {
        "format_version": FORMAT_VERSION,
        "fingerprint": fingerprint(planner.config),
        "planner_config": dataclasses.asdict(planner.config),
        "entries": [entries[spec.name] for spec in specs],
    }
    index_path = directory / INDEX_FILE
    header = "# Generated by ./kuavo plan-library (cdm_planner.library); do not edit by hand.\n"
    index_path.write_text(header + yaml.safe_dump(index, sort_keys=False, allow_unicode=True))
    log(f"wrote {len(entries)} entries to {directory}")
    return index_path


def _solve_chained(planner, spec, specs, solved: dict, directory: Path, kept: dict) -> Trajectory:
    """A chained jump's cold solve from the touchdown of the entry it starts from (listed and
    solved before it in ``specs``, or kept in ``directory``), seeded with the nearest jump from standing
    (:func:`~cdm_planner.kinodynamic.chained_guess`), or with :attr:`JumpSpec.guess_from`."""

    before = _entry(spec.start_from, solved, directory, kept)
    if spec.guess_from is not None:
        return solve_chained(planner, spec, before, _entry(spec.guess_from, solved, directory, kept))
    standing = [
        s for s in specs if s.start_from is None and s.apex_rise is None and (s.name in solved or s.name in kept)
    ]
    nearest = min(standing, key=lambda s: abs(s.takeoff_velocity_x - spec.takeoff_velocity_x))
    return solve_chained(planner, spec, before, _entry(nearest.name, solved, directory, kept))


def _entry(name: str, solved: dict, directory: Path, kept: dict) -> Trajectory:
    """The plan of entry ``name``: solved in this run, else kept in ``directory``."""
    if name in solved:
        return solved[name]
    return load_trajectory(directory / kept[name]["file"], JumpSpec(**kept[name]["spec"]))


def main(argv: list[str] | None = None) -> int:
    """``./kuavo plan-library``: regenerate the library (about a minute on two cores)."""
    parser = argparse.ArgumentParser(prog="kuavo plan-library", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=None, help=f"directory (default: {source_library_dir()})")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        help="re-solve only these entries, keep the others of the library as they are",
    )
    parser.add_argument(
        "--extras",
        nargs="+",
        choices=sorted(EXTRAS),
        default=(),
        help="also solve these sets of jumps (cdm_planner.jumps.EXTRAS) after the library's; needs --out",
    )
    args = parser.parse_args(argv)
    if args.extras and (args.out is None or Path(args.out).resolve() == source_library_dir().resolve()):
        print("kuavo plan-library: --extras writes a library of its own; give it --out DIR", file=sys.stderr)
        return 2
    specs = LIBRARY + tuple(spec for name in args.extras for spec in EXTRAS[name])
    try:
        generate(specs, args.out, plots=not args.no_plots, only=tuple(args.only) if args.only else None)
    except LibraryError as exc:
        print(f"kuavo plan-library: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
