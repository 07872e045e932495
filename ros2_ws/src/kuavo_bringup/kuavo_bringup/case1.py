"""Case 1 Monte Carlo (Sec. IV, Fig. 5): in-place jump, torso torque in flight, CDM vs SRBM.

ROS-free; each run is :func:`kuavo_bringup.jump_loop.run_jumps`. Per (magnitude, seed) one
disturbance is drawn from ``numpy.random.default_rng(seed)``:
- axis pitch or roll;
- sign ±;
- onset uniform within ±``onset_spread`` of the reference apex;
- duration ``duration``.

Both inertia models run on the *same* draw, each for ``SETTLE`` seconds after the plan
ends. Per run the JSON has

* ``recovered``: touched down, no fall, standing still at the end, feet down
  (:func:`kuavo_bringup.jump_loop.standing_still`);
* ``landed``: recovered and the peak torso tilt below ``outcome.LANDED_TILT`` (the issue's
  definition of a landing);

and the rates of both versus magnitude go to JSON and a PNG (solid: landed, dashed:
recovered). The runs use both cores (process pool).

``./kuavo case1-sweep --seeds 50 --magnitudes 0 10 20 30 40`` is the full sweep (not in CI;
``tests/`` runs a one-seed smoke version).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kuavo_bringup.outcome import LANDED_TILT, landed

SETTLE = 1.0
"""Standing time after the plan's end [s]: a robot still creeping over its toes 0.3 s after
the plan (the scenarios' rest) fell 0.5 s later (Case 1's draw, before the landing
reference stood the CoM over the feet)."""

REFERENCE_APEX = 1.344
"""Sim time of the CoM apex of the undisturbed in-place jump [s] (takeoff 1.208 s, touchdown 1.514 s)."""


@dataclass(frozen=True)
class Draw:
    magnitude: float  # [N·m]
    seed: int
    axis: str  # "pitch" or "roll"
    sign: float
    onset: float  # [s]


def draw(magnitude: float, seed: int, onset_spread: float = 0.05) -> Draw:
    rng = np.random.default_rng(seed)
    axis = "pitch" if rng.random() < 0.5 else "roll"
    sign = 1.0 if rng.random() < 0.5 else -1.0
    onset = REFERENCE_APEX + rng.uniform(-onset_spread, onset_spread)
    return Draw(float(magnitude), int(seed), axis, sign, float(onset))


def run_one(args: tuple[Draw, str, float]) -> dict:
    """One jump with the draw's disturbance; returns a JSON-able record."""
    from kuavo_bringup.jump_loop import JumpScenario, run_jumps, standing_still
    from kuavo_sim_bridge.simulation import Disturbance

    d, model, duration = args
    torque = np.zeros(3)
    torque[1 if d.axis == "pitch" else 0] = d.sign * d.magnitude
    disturbances = (Disturbance(d.onset, duration, torque_W=tuple(torque)),) if d.magnitude > 0 else ()
    started = time.perf_counter()
    trace = run_jumps(JumpScenario(jumps=("in_place",), inertia_model=model, disturbances=disturbances, rest=SETTLE))
    jump = trace.jumps[0]
    recovered = bool(jump.no_fall and not trace.fallen and standing_still(trace))
    peak_tilt = float(trace.tilt_deg.max())
    return {
        "model": model,
        "magnitude": d.magnitude,
        "seed": d.seed,
        "axis": d.axis,
        "sign": d.sign,
        "onset": d.onset,
        "landed": landed(recovered, peak_tilt, feet_down=True),  # recovered: standing, both feet down
        "recovered": recovered,
        "fall_reason": trace.reason,
        "max_tilt_deg": peak_tilt,
        "wall_time_s": time.perf_counter() - started,
    }


def sweep(magnitudes, seeds: int, models=("cdm", "srbm"), duration: float = 0.1, workers: int = 2) -> list[dict]:
    jobs = [(draw(m, s), model, duration) for m in magnitudes for s in range(seeds) for model in models]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(run_one, jobs))


def success_rates(records: list[dict], key: str = "landed") -> dict[str, dict[float, float]]:
    """Per model and magnitude, the fraction of runs with ``key`` ("landed" or "recovered") true."""
    rates: dict[str, dict[float, float]] = {}
    for model in sorted({r["model"] for r in records}):
        for m in sorted({r["magnitude"] for r in records}):
            runs = [r[key] for r in records if r["model"] == model and r["magnitude"] == m]
            rates.setdefault(model, {})[m] = float(np.mean(runs))
    return rates


def plot(records: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = len({r["seed"] for r in records})
    fig, ax = plt.subplots(figsize=(6, 4))
    recovered = success_rates(records, "recovered")
    for (model, by_mag), color in zip(success_rates(records).items(), ("C0", "C1", "C2"), strict=False):
        ax.plot(list(by_mag), [100 * v for v in by_mag.values()], "o-", color=color, label=f"{model.upper()} landed")
        again = recovered[model]
        ax.plot(list(again), [100 * v for v in again.values()], "s--", color=color, alpha=0.6,
                label=f"{model.upper()} recovered (any tilt)")  # fmt: skip
    ax.set_xlabel("torso torque for 0.1 s in flight [N·m]")
    ax.set_ylabel("runs [%]")
    ax.set_ylim(-5, 105)
    ax.set_title(f"Case 1 Monte Carlo: in-place jump, {seeds} draws per magnitude")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kuavo case1-sweep", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50, help="draws per magnitude (both models use the same)")
    parser.add_argument("--magnitudes", type=float, nargs="+", default=[0.0, 10.0, 20.0, 30.0, 40.0])
    parser.add_argument("--models", nargs="+", default=["cdm", "srbm"], choices=["cdm", "srbm"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs") / "case1-sweep")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    records = sweep(args.magnitudes, args.seeds, tuple(args.models), workers=args.workers)
    rates, recovered = success_rates(records), success_rates(records, "recovered")
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {
        "success_rate": rates,
        "recovered_rate": recovered,
        "landed_tilt_deg": LANDED_TILT,
        "settle_s": SETTLE,
        "runs": records,
    }
    (args.out / "case1.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot(records, args.out / "case1.png")
    for name, table in (("landed", rates), ("recovered", recovered)):
        for model, by_mag in table.items():
            cells = "  ".join(f"{m:4.0f} N·m: {100 * v:5.1f} %" for m, v in by_mag.items())
            print(f"{model.upper():5s} {name:9s} {cells}")
    print(f"[case1] {len(records)} runs in {time.perf_counter() - started:.0f} s; results in {args.out}")
    return 0
