"""The benchmarks of ``./kuavo bench``, by name.

Each entry takes ``quick`` (finish in seconds, for CI smoke runs) and returns
:class:`~kuavo_bringup.timing.BenchResult` records. Later components register
theirs here (planner, mpc, ik, wbc, sim, loop).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pinocchio as pin

from kuavo_bringup.timing import BenchResult, summarise, time_calls
from kuavo_description.centroidal_inertia import ccrbi_decomposition
from kuavo_description.model import load_kuavo


def bench_model(quick: bool) -> list[BenchResult]:
    """Model-level kernels every controller calls: CMM, CCRBI, Eq. (9) split, a physics step."""
    kuavo = load_kuavo()
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    rng = np.random.default_rng(0)
    q = kuavo.random_configuration(rng)
    v = rng.normal(size=model.nv)
    n = 300 if quick else 5000
    results = [
        summarise(
            "model.pin_computeCentroidalMap",
            time_calls(lambda: pin.computeCentroidalMap(model, data, q), n),
            "us",
            notes="Pinocchio A(q), Eq. (2)",
        ),
        summarise(
            "model.pin_ccrba", time_calls(lambda: pin.ccrba(model, data, q, v), n), "us", notes="Pinocchio CCRBI + A(q)"
        ),
        summarise(
            "model.ccrbi_decomposition",
            time_calls(lambda: ccrbi_decomposition(model, data, q), n),
            "us",
            notes="Eq. (9) split, Python loop over links",
        ),
    ]
    mj_model = kuavo.mj_model
    mj_data = kuavo.create_mj_data("home")

    def step() -> None:
        mujoco.mj_step(mj_model, mj_data)

    steps = time_calls(step, n)
    results.append(
        summarise(
            "model.mj_step",
            steps,
            "us",
            notes=f"MuJoCo scene.xml step, dt={mj_model.opt.timestep} s ({1.0 / np.median(steps):.0f} steps/s)",
        )
    )
    return results


BENCHMARKS: dict[str, Callable[[bool], list[BenchResult]]] = {
    "model": bench_model,
}
