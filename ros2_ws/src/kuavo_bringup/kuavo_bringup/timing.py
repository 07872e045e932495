"""Benchmark primitives: time a callable, summarise as the JSON record of ``./kuavo bench``.

ROS-free. Record format (ARCHITECTURE.md, "The command line")::

    {"name", "unit", "median", "p99", "n", "paper", "reference_median", "notes"}
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class BenchResult:
    name: str
    unit: str
    median: float
    p99: float
    n: int
    paper: float | None = None
    reference_median: float | None = None
    notes: str = ""

    def to_json(self) -> dict:
        return asdict(self)


def time_calls(
    fn: Callable[[], object], n: int, warmup: int = 10, setup: Callable[[], object] | None = None
) -> np.ndarray:
    """Wall time of ``n`` calls of ``fn`` [s], each timed on its own; ``setup()``, untimed, before
    every call (e.g. put a stateful controller back on the state being timed)."""
    samples = np.empty(n)
    for i in range(-warmup, n):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        if i >= 0:
            samples[i] = time.perf_counter() - t0
    return samples


def summarise(
    name: str,
    samples_s: np.ndarray,
    unit: str = "ms",
    paper: float | None = None,
    reference_median: float | None = None,
    notes: str = "",
) -> BenchResult:
    scale = {"s": 1.0, "ms": 1e3, "us": 1e6}[unit]
    return BenchResult(
        name=name,
        unit=unit,
        median=float(np.median(samples_s) * scale),
        p99=float(np.percentile(samples_s, 99) * scale),
        n=len(samples_s),
        paper=paper,
        reference_median=reference_median,
        notes=notes,
    )


def format_table(results: list[BenchResult]) -> str:
    def num(x: float | None) -> str:
        return "-" if x is None else f"{x:.4g}"

    header = f"{'benchmark':<34}{'unit':>6}{'median':>11}{'p99':>11}{'n':>8}{'paper':>9}{'reference':>11}  notes"
    lines = [header, "-" * len(header)]
    for r in results:
        lines.append(
            f"{r.name:<34}{r.unit:>6}{num(r.median):>11}{num(r.p99):>11}{r.n:>8}{num(r.paper):>9}"
            f"{num(r.reference_median):>11}  {r.notes}"
        )
    return "\n".join(lines)
