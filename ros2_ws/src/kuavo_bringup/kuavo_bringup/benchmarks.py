"""The benchmarks of ``./kuavo bench``, by name.

Each entry takes ``quick`` (finish in seconds, for CI smoke runs) and returns
:class:`~kuavo_bringup.timing.BenchResult` records. Later components register
theirs here (planner, mpc, ik, wbc, sim, loop).
"""

from __future__ import annotations

import time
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


def bench_sim(quick: bool) -> list[BenchResult]:
    """The sim core alone, then the node graph's real-time factor in lockstep (500 Hz and 1 kHz control)."""
    import tempfile
    from pathlib import Path

    from kuavo_bringup.ros_scenarios import HoldScenario, run_hold_scenario
    from kuavo_sim_bridge.hold_controller import JointPdHold
    from kuavo_sim_bridge.simulation import KuavoSim

    sim = KuavoSim()
    law = JointPdHold(sim.kuavo.joint_names, sim.torque_limits)
    q_ref = sim.data.qpos[sim.kuavo.mj_qpos_index].copy()

    def tick() -> None:
        s = sim.sense()
        sim.step(law.torques(q_ref, s.joints.position, s.joints.velocity))

    ticks = time_calls(tick, 500 if quick else 5000)
    per_step = np.median(ticks) / sim.config.steps_per_control
    results = [
        summarise(
            "sim.core_tick",
            ticks,
            "us",
            notes=f"sense + 2 physics steps + PD; {1.0 / per_step:.0f} physics steps/s incl. sensing, "
            f"in-process RTF {0.002 / np.median(ticks):.1f}",
        ),
    ]
    duration = 2.0 if quick else 10.0
    for rate in (500.0, 1000.0):
        with tempfile.TemporaryDirectory() as tmp:
            r = run_hold_scenario(HoldScenario(duration=duration, control_rate_hz=rate), Path(tmp) / "run")
        rtf = float(r.sim_summary.get("rtf", float("nan")))
        results.append(
            BenchResult(
                name=f"sim.graph_rtf_{rate:.0f}hz",
                unit="x",
                median=rtf,
                p99=rtf,
                n=1,
                paper=None,
                reference_median=None,
                notes=f"lockstep graph sim+estimator+hold+recorder, {duration:.0f} s sim, goal >= 1.0 at 500 Hz",
            )
        )
    return results


def bench_planner(quick: bool) -> list[BenchResult]:
    """Eq. (7) with IPOPT: cold solves per library entry, warm starts from the nearest entry.

    The one-off CasADi expansion of each NLP (per schedule and start mode) is excluded
    from the solve times and reported as its own row. A warm row's reference is the
    cold solve of the same target from IPOPT's default initial guess.
    """
    import dataclasses

    from cdm_planner.library import TrajectoryLibrary
    from cdm_planner.online import OnlinePlanner

    online = OnlinePlanner(TrajectoryLibrary.load())
    planner, library = online.planner, online.library
    repeats = 1 if quick else 3
    results: list[BenchResult] = []
    setups: list[float] = []

    def solve(spec, guess=None, cold=False) -> tuple[float, int]:
        trajectory = planner.solve(spec, initial_guess=guess, cold=cold)
        if trajectory.stats["solver_setup"]:  # the first solve of an NLP also expands it: time that apart
            first = trajectory.stats["wall_time_s"]
            trajectory = planner.solve(spec, initial_guess=guess, cold=cold)
            setups.append(first - trajectory.stats["wall_time_s"])
        return trajectory.stats["wall_time_s"], trajectory.stats["iterations"]

    # Jumps from standing; a chained entry's cold solve needs its start entry's touchdown and
    # seed (``./kuavo plan-library`` records its IPOPT statistics in index.yaml).
    from_standing = [e.spec.name for e in library.entries if e.spec.start_from is None]
    cold_names = ["forward_1.0"] if quick else from_standing
    for name in cold_names:
        spec = library.entry(name).spec
        runs = [solve(spec) for _ in range(repeats)]
        times = np.array([t for t, _ in runs])
        results.append(
            summarise(
                f"planner cold {name}", times, "s", paper=10.0, notes=f"{runs[0][1]} it; paper 1-10 s; goal <= 5 s"
            )
        )
    velocities = [0.75] if quick else [0.25, 0.75, 1.25, 1.75]
    for velocity in velocities:
        spec = online.spec_for(velocity)
        entry = library.nearest(spec).spec.name
        guess = library.trajectory(entry)
        runs = [solve(spec, guess) for _ in range(repeats)]
        cold_time, cold_iterations = solve(dataclasses.replace(spec))
        times = np.array([t for t, _ in runs])
        results.append(
            summarise(
                f"planner warm {velocity} m/s",
                times,
                "s",
                paper=10.0,
                reference_median=cold_time,
                notes=f"from {entry}: {runs[0][1]} it (cold {cold_iterations} it); goal <= 0.5 s",
            )
        )
    # In-place commands between the library's apex rises (/cmd_jump linear.z): a cold solve
    # seeded with the nearest entry's primal values (OnlinePlanner.plan), against IPOPT's own start.
    for rise in [0.15] if quick else [0.12, 0.15, 0.18]:
        spec = online.spec_for(0.0, 0.0, rise)
        entry = library.nearest(spec).spec.name
        runs = [solve(spec, library.trajectory(entry), cold=True) for _ in range(repeats)]
        cold_time, cold_iterations = solve(spec)
        times = np.array([t for t, _ in runs])
        results.append(
            summarise(
                f"planner in place {rise} m apex",
                times,
                "s",
                paper=10.0,
                reference_median=cold_time,
                notes=f"{spec.flight_duration:.2f} s flight, seeded from {entry}: {runs[0][1]} it "
                f"(IPOPT's start {cold_iterations} it)",
            )
        )
    results.append(
        summarise(
            "planner NLP expansion (one-off)", np.array(setups), "s", notes="per schedule and start mode, at start-up"
        )
    )
    # Chaining without a solve (keep_jumping with chained_plans: library): 1.0 m/s after a
    # chained 1.0 m/s jump, against the chained re-solve of the same command (chained_plans: solve).
    before = library.trajectory("chained_1.0")
    times = time_calls(lambda: online.library_chained(1.0, before), 20 if quick else 200)
    reference = None
    if not quick:
        online.plan_chained(1.0, before)  # builds the chained NLP
        reference = online.plan_chained(1.0, before).stats["wall_time_s"] * 1e3
    results.append(
        summarise(
            "planner chained 1.0 m/s, library entry (no solve)",
            times,
            "ms",
            reference_median=reference,
            notes="after chained_1.0; reference: the chained re-solve of the same command",
        )
    )
    return results


def real_time_iterations(solver, windows, ticks, state) -> np.ndarray:
    """Wall times [s] of one SQP iteration per tick from the previous solution shifted by a
    knot; the first tick is solved to convergence and not counted."""
    previous, times = None, []
    for t in ticks:
        ref = windows.window(t)
        if previous is None:
            previous = solver.solve(state(ref), ref, max_iterations=30)
            continue
        previous = solver.solve(state(ref), ref, initial=previous.shifted(), max_iterations=1)
        times.append(previous.stats["wall_time_s"])
    return np.array(times)


def bench_mpc(quick: bool) -> list[BenchResult]:
    """Eq. (17) along the in-place plan (states taken from the plan, 10 ms apart, through launch,
    flight and landing): the fast solver as real-time iterations (one SQP iteration from the
    previous solution shifted by a knot) for CDM and SRBM, the fast solver and IPOPT to
    convergence on the same states, and OSQP on the same LQ subproblem."""
    from cdm_mpc.fast_solver import FastMpc
    from cdm_mpc.inertia_model import InertiaModelConfig
    from cdm_mpc.ipopt_solver import IpoptMpc
    from cdm_mpc.problem import MpcConfig, MpcState, input_bounds
    from cdm_mpc.qp_baseline import OsqpLq
    from cdm_mpc.reference import PlanReference
    from cdm_planner.library import TrajectoryLibrary

    plan = TrajectoryLibrary.load().trajectory("in_place")
    ticks = np.arange(0.2, 1.4, 0.01)[: 8 if quick else None]
    converged_ticks = ticks[:: max(1, len(ticks) // (2 if quick else 10))]
    results: list[BenchResult] = []
    kuavo = load_kuavo()

    def state(ref) -> MpcState:
        return MpcState(r=ref.r[0], rd=ref.rd[0], h=ref.h[0], L=ref.L[0], rho=ref.rho[0])

    reference_median = {}
    for model in ("cdm", "srbm"):
        config = MpcConfig(inertia=InertiaModelConfig(model=model))
        fast = FastMpc(config, kuavo)
        ipopt = IpoptMpc(config, kuavo) if model == "cdm" or not quick else None
        windows = PlanReference(plan, 0.0, config, fast.dynamics.inertia)
        ipopt_times, fast_times, gaps = [], [], []
        for t in converged_ticks:
            ref = windows.window(t)
            a = ipopt.solve(state(ref), ref) if ipopt is not None else None
            b = fast.solve(state(ref), ref, max_iterations=30)
            fast_times.append(b.stats["wall_time_s"])
            if a is not None:
                ipopt_times.append(a.stats["wall_time_s"])
                gaps.append(abs(b.cost - a.cost) / a.cost)
        if ipopt_times:
            reference_median[model] = float(np.median(ipopt_times))
            results.append(
                summarise(f"mpc ipopt reference {model}", np.array(ipopt_times), "ms", paper=20.0, notes="to 1e-9")
            )
        results.append(
            summarise(
                f"mpc fast converged {model}",
                np.array(fast_times),
                "ms",
                paper=20.0,
                reference_median=reference_median.get(model, 0.0) * 1e3 or None,
                notes=f"cost within {100 * max(gaps, default=0):.3f} % of IPOPT",
            )
        )
        rti = real_time_iterations(fast, windows, ticks, state)
        results.append(
            summarise(
                f"mpc fast real-time iteration {model}",
                rti,
                "ms",
                paper=20.0,
                reference_median=reference_median.get(model, 0.0) * 1e3 or None,
                notes="1 SQP iteration from the shifted solution; goal <= 2 ms median, <= 5 ms p99",
            )
        )
        if model == "cdm":
            ref = windows.window(ticks[0])
            x0 = state(ref).vector()
            x_bar, u_bar = fast.initial_guess(state(ref), ref)
            lb, ub = input_bounds(config, ref.contact)
            lq = fast.linearise(x0, x_bar, u_bar, ref, lb, ub)
            lq_times = time_calls(lambda lq=lq, fast=fast: fast.solve_lq(lq), 3 if quick else 10, warmup=1)
            ddp_times = time_calls(lambda lq=lq, fast=fast: fast.solve_lq_boxfddp(lq), 3 if quick else 10, warmup=1)
            osqp_solver = OsqpLq(lq, eps=1e-3)
            osqp_times = time_calls(lambda lq=lq, s=osqp_solver: s.solve(lq), 1, warmup=0)
            _, status = osqp_solver.solve(lq)
            results.append(
                summarise(
                    f"mpc LQ subproblem {fast.lq_solver}", lq_times, "ms", reference_median=float(osqp_times[0] * 1e3),
                    notes="first (cold) subproblem to convergence; reference: OSQP",
                )
            )  # fmt: skip
            results.append(
                summarise(
                    "mpc LQ subproblem boxfddp", ddp_times, "ms", reference_median=float(np.median(lq_times) * 1e3),
                    notes="same subproblem, crocoddyl BoxFDDP (20 iterations max) + setLQR; reference: the kernel",
                )
            )  # fmt: skip
            results.append(
                summarise(
                    "mpc LQ subproblem osqp", osqp_times, "ms",
                    notes=f"same QP, 5224 variables, eps 1e-3: {status}",
                )
            )  # fmt: skip
            rti_ddp = real_time_iterations(FastMpc(config, kuavo, lq_solver="boxfddp"), windows, ticks, state)
            results.append(
                summarise(
                    "mpc fast real-time iteration cdm, boxfddp LQ", rti_ddp, "ms", paper=20.0,
                    notes="the same real-time iterations with crocoddyl BoxFDDP for the LQ subproblem",
                )
            )  # fmt: skip
    return results


def _jump_states(quick: bool):
    """(q, v, stance, targets) along the in-place library jump (launch, flight, landing), 50 ms knots."""
    from cdm_planner.library import TrajectoryLibrary
    from momentum_ik.cmik import CentroidalTarget

    plan = TrajectoryLibrary.load().trajectory("in_place")
    knots = range(0, len(plan.t) - 1, 4 if quick else 1)
    dt = np.diff(plan.t)
    states = []
    for k in knots:
        target = CentroidalTarget(
            p_W_com=plan.r[k + 1],
            v_W_com=plan.rd[k + 1],
            h=plan.h[k + 1],
            p_W_contacts=plan.rho[k + 1],
            v_W_contacts=(plan.rho[k + 1] - plan.rho[k]) / dt[k],
            R_W_torso_nominal=np.eye(3),
        )
        states.append((plan.q[k], plan.v[k], plan.q[k + 1], plan.v[k + 1], (plan.v[k + 1] - plan.v[k]) / dt[k],
                       bool(plan.stance[k]), target))  # fmt: skip
    return states


def bench_ik(quick: bool) -> list[BenchResult]:
    """CMIK Eq. (19) and Eq. (18) and the landing law Eq. (22) on the states of the in-place jump."""
    from momentum_ik.cmik import InstantaneousCmik, SimplifiedCmik
    from momentum_ik.kinematics import WholeBodyKinematics
    from momentum_ik.landing import LandingController

    kuavo = load_kuavo()
    states = _jump_states(quick)
    repeat = 20 if quick else 200
    results = []
    for name, cls, paper, goal in (
        ("ik cmik eq19 simplified", SimplifiedCmik, 1.0, 0.1),
        ("ik cmik eq18 instantaneous", InstantaneousCmik, 2.5, 0.5),
    ):
        ik = cls(kuavo)
        samples = []
        for q, v, *_, target in states:
            # Every call one tick from the jump's state: stepping on without the reset integrated
            # the IK 0.4 s along the target's foot velocities, into a singular KKT system.
            samples.append(
                time_calls(
                    lambda ik=ik, target=target: ik.step(target, 0.002),
                    repeat,
                    warmup=2,
                    setup=lambda ik=ik, q=q, v=v: ik.reset(q, v),
                )
            )
        results.append(
            summarise(name, np.concatenate(samples), "ms", paper=paper,
                      notes=f"{len(states)} states of the in-place jump, one control tick; goal <= {goal} ms")
        )  # fmt: skip
    law = LandingController()
    kin = WholeBodyKinematics(kuavo)
    samples = []
    for q, v, *_, target in states:
        kin.update(q)
        H = kin.A_G @ v
        est = (kin.p_W_com.copy(), H[:3] / kin.mass, kin.p_W_contacts.copy(), (kin.J_W_contacts @ v).reshape(4, 3))
        mpc = (target.p_W_com, target.v_W_com, target.p_W_contacts, target.v_W_contacts)
        samples.append(time_calls(lambda est=est, mpc=mpc: law.targets(*est, *mpc), repeat, warmup=2))
    results.append(
        summarise(
            "ik landing eq22", np.concatenate(samples), "ms", paper=0.1, notes="4 contact points; goal <= 0.05 ms"
        )
    )
    return results


def bench_wbc(quick: bool) -> list[BenchResult]:
    """The WBC QP along the in-place jump (stance and flight), warm from tick to tick; OSQP on the same QPs."""
    import osqp
    from scipy import sparse

    from momentum_ik.wbc import WbcReference, WholeBodyController

    kuavo = load_kuavo()
    wbc = WholeBodyController(kuavo)
    states = _jump_states(quick)
    repeat = 10 if quick else 100
    solve, qp_only, reference, gaps = [], [], [], []
    for q, v, q_ref, v_ref, a_ref, stance, _ in states:
        ref = WbcReference(q_ref, v_ref, a_ref, np.full(4, stance))
        solve.append(time_calls(lambda q=q, v=v, ref=ref: wbc.solve(q, v, ref), repeat, warmup=2))
        out = wbc.solve(q, v, ref)
        qp_only.append(out.solve_time)
        qp = wbc.build(q, v, ref)
        P = sparse.csc_matrix(np.triu(qp.H))
        A = sparse.csc_matrix(np.vstack([qp.A, qp.C]))
        lower, upper = np.concatenate([qp.b, qp.lower]), np.concatenate([qp.b, qp.upper])
        started = time.perf_counter()
        solver = osqp.OSQP()
        solver.setup(P, qp.g, A, lower, upper, verbose=False, eps_abs=1e-6, eps_rel=1e-6, polishing=True)
        result = solver.solve()
        reference.append(time.perf_counter() - started)
        gaps.append(float(np.abs(result.x[: wbc.nv] - out.qdd).max()))
    results = [
        summarise("wbc qp tick", np.concatenate(solve), "ms", reference_median=float(np.median(reference) * 1e3),
                  notes=f"build + ProxQP + torques, {len(states)} jump states; goal <= 0.5 ms; "
                        f"reference: OSQP cold on the same QP (max |dq̈| {max(gaps):.1e})"),
        summarise("wbc proxqp solve only", np.array(qp_only), "ms", notes="update + solve of the dense QP"),
    ]  # fmt: skip
    return results


def tick_budget(trace, wall: float) -> str:
    """Where a control tick's wall time went on average: the MPC (its solves spread over every
    tick), each of the loop's stages, and the loop's own bookkeeping (the rest)."""
    ticks = len(trace.t)
    parts = {"MPC": trace.mpc_time.sum(), **{k: v.sum() for k, v in trace.stage_time.items()}}
    parts["loop"] = wall - sum(parts.values())
    text = " + ".join(f"{k} {v / ticks * 1e3:.2f}" for k, v in parts.items())
    return f"per tick {text} = {wall / ticks * 1e3:.2f} ms"


def bench_loop(quick: bool) -> list[BenchResult]:
    """Real-time factor of the in-process jumping loop (500 Hz and 1 kHz control), of the WBC
    node graph standing, and (not with ``quick``) of the jumping node graph during an in-place
    jump (500 Hz and 1 kHz), all lockstep."""
    import tempfile
    from pathlib import Path

    from kuavo_bringup.jump_loop import STAGES, JumpScenario, run_jumps
    from kuavo_bringup.ros_scenarios import HoldScenario, JumpGraphScenario, run_hold_scenario, run_jump_graph

    results: list[BenchResult] = []
    duration = 1.5 if quick else 2.8
    for rate in (500.0, 1000.0):
        started = time.perf_counter()
        trace = run_jumps(JumpScenario(jumps=("in_place",), control_rate_hz=rate, duration=duration))
        wall = time.perf_counter() - started
        rtf = float(trace.t[-1] / wall)
        outcome = "landed" if trace.jumps and trace.jumps[0].landed else "did not land"
        results.append(
            BenchResult(
                name=f"loop.inprocess_rtf_{rate:.0f}hz", unit="x", median=rtf, p99=rtf, n=1, paper=None,
                reference_median=None,
                notes=f"in-place jump, {trace.t[-1]:.1f} s sim ({outcome}); "
                f"MPC {np.median(trace.mpc_time) * 1e3:.1f} ms median per 10 ms, "
                f"IK+WBC {np.median(trace.control_time) * 1e3:.2f} ms per tick; {tick_budget(trace, wall)}; goal >= 3",
            )
        )  # fmt: skip
        for stage in ("mpc", *STAGES):
            times = (trace.mpc_time if stage == "mpc" else trace.stage_time[stage]) * 1e3
            per = "solve (every MPC tick)" if stage == "mpc" else "control tick"
            results.append(
                BenchResult(
                    name=f"loop.inprocess_{rate:.0f}hz.{stage}", unit="ms", median=float(np.median(times)),
                    p99=float(np.percentile(times, 99)), n=len(times), paper=None, reference_median=None,
                    notes=f"per {per}; {times.sum() / len(trace.t):.3f} ms per control tick on average",
                )
            )  # fmt: skip
    graph_duration = 2.0 if quick else 5.0
    with tempfile.TemporaryDirectory() as tmp:
        r = run_hold_scenario(HoldScenario(duration=graph_duration, controller="wbc", record=False), Path(tmp) / "run")
    rtf = float(r.sim_summary.get("rtf", float("nan")))
    results.append(
        BenchResult(
            name="loop.graph_wbc_standing_rtf_500hz", unit="x", median=rtf, p99=rtf, n=1, paper=None,
            reference_median=None,
            notes=f"lockstep graph sim+estimator+ik_node+wbc_node, standing {graph_duration:.0f} s; goal >= 1.0",
        )
    )  # fmt: skip
    for rate in () if quick else (500.0, 1000.0):
        scenario = JumpGraphScenario(control_rate_hz=rate)
        with tempfile.TemporaryDirectory() as tmp:
            r = run_jump_graph(scenario, Path(tmp) / "run")
        s = r.sim_summary
        rtf = float(s.get("rtf", float("nan")))
        results.append(
            BenchResult(
                name=f"loop.graph_jump_rtf_{rate:.0f}hz", unit="x", median=rtf, p99=rtf, n=1, paper=None,
                reference_median=None,
                notes=f"lockstep jumping graph (sim, estimator, planner, supervisor, mpc, ik, wbc, recorder), "
                f"in-place jump, {scenario.duration:.1f} s sim ({'fell' if s.get('fallen') else 'stood'}); "
                "goal >= 1.0 at 500 Hz",
            )
        )  # fmt: skip
    return results


def bench_dds(quick: bool) -> list[BenchResult]:
    """The middleware's cost per message with the graph's QoS and executor
    (:mod:`kuavo_bringup.ros_bench`): publish time per kind, and one lockstep hop."""
    from kuavo_bringup.ros_bench import FAN_OUT, measure

    samples = measure(n=100 if quick else 1000)
    publish = f"publish() with {FAN_OUT} subscriber processes, reliable, the graph's QoS"
    hop = "JointState to an echo process and back, half the round trip (rclpy dispatch included)"
    return [
        summarise(f"dds.{key}", times, unit="us", notes=hop if key == "hop" else publish)
        for key, times in samples.items()
    ]


BENCHMARKS: dict[str, Callable[[bool], list[BenchResult]]] = {
    "model": bench_model,
    "sim": bench_sim,
    "planner": bench_planner,
    "mpc": bench_mpc,
    "ik": bench_ik,
    "wbc": bench_wbc,
    "loop": bench_loop,
    "dds": bench_dds,
}
