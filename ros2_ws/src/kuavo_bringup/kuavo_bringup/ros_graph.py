"""Launch-free graph runner: start nodes as processes exactly as ``ros2 run`` would.

Each node is ``install/<pkg>/lib/<pkg>/<exe> --ros-args --params-file <yaml> [-p k:=v ...]``.
The runner streams every node's output with a ``[node]`` prefix, waits until the
graph is up (each expected topic has its publishers and subscribers matched,
seen from the runner's own rclpy node), can call services (e.g. unpause the sim),
and stops everything cleanly: SIGINT, then SIGTERM, then SIGKILL. It reports a
node that died (exited before being told to stop, or with a non-zero status).

Isolation: every graph gets its own ``ROS_DOMAIN_ID`` and localhost-only discovery,
so tests and the demo never see each other's topics.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import rclpy

from kuavo_description.model import package_share_dir
from kuavo_description.ros_common import STACK_DUMP_SIGNAL, GraphNode, make_executor


def install_prefix() -> Path:
    """The colcon install directory (``ros2_ws/install``)."""
    return package_share_dir().parents[2]


@dataclass(frozen=True)
class NodeSpec:
    """One node process.

    Attributes:
        name: log prefix and key (usually the node name).
        package: ament package that installs the executable.
        executable: console script name in ``lib/<package>/``.
        params_file: YAML passed with ``--params-file`` (None: the package's
            ``config/<executable>.yaml`` if it exists).
        overrides: extra ``-p name:=value`` parameters.
    """

    name: str
    package: str
    executable: str
    params_file: Path | None = None
    overrides: dict[str, object] = field(default_factory=dict)

    def command(self) -> list[str]:
        prefix = install_prefix() / self.package
        exe = prefix / "lib" / self.package / self.executable
        if not exe.exists():
            raise FileNotFoundError(f"{exe} is not installed: build the workspace (./kuavo env)")
        params = self.params_file or prefix / "share" / self.package / "config" / f"{self.executable}.yaml"
        args = [str(exe), "--ros-args"]
        if Path(params).exists():
            args += ["--params-file", str(params)]
        for key, value in self.overrides.items():
            args += ["-p", f"{key}:={_param_text(value)}"]
        return args


def _param_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    return str(value)


@dataclass(frozen=True)
class TopicExpectation:
    """The graph is up when ``topic`` has at least these many publishers and subscribers."""

    topic: str
    publishers: int = 1
    subscribers: int = 1


class GraphError(RuntimeError):
    """A node died, or the graph did not come up in time."""


class Graph:
    """A set of running node processes plus an observer node of the runner's own."""

    def __init__(
        self, nodes: list[NodeSpec], domain_id: int | None = None, log: TextIO | None = sys.stdout, quiet: bool = False
    ) -> None:
        self.nodes = nodes
        self.domain_id = random.randint(1, 200) if domain_id is None else domain_id
        self.log = log
        self.quiet = quiet
        self.processes: dict[str, subprocess.Popen] = {}
        self.output: dict[str, list[str]] = {n.name: [] for n in nodes}
        self._threads: list[threading.Thread] = []
        self._stopping = False
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.observer = GraphNode("graph_runner", context=self.context)
        # Single-threaded: the runner lives in the caller's process (a test, the demo). The events
        # executor clears its subscriptions' callbacks when it shuts down or is collected, at a
        # time the garbage collector sets; after the node was destroyed that touches destroyed
        # handles (a pytest process segfaulted once in a test tearing down that way).
        self.executor = make_executor(context=self.context, kind="single")
        self.executor.add_node(self.observer)

    # -- processes --------------------------------------------------------------------
    @property
    def env(self) -> dict[str, str]:
        return dict(
            os.environ,
            ROS_DOMAIN_ID=str(self.domain_id),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            PYTHONUNBUFFERED="1",
            RCUTILS_COLORIZED_OUTPUT="0",
        )

    def start(self) -> Graph:
        for spec in self.nodes:
            proc = subprocess.Popen(
                spec.command(), env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
            )
            self.processes[spec.name] = proc
            thread = threading.Thread(target=self._pump, args=(spec.name, proc), daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            line = line.rstrip("\n")
            self.output[name].append(line)
            if self.log is not None and not self.quiet:
                print(f"[{name}] {line}", file=self.log, flush=True)

    def dead(self) -> dict[str, int]:
        """Nodes that have exited, with their status."""
        return {n: p.returncode for n, p in self.processes.items() if p.poll() is not None}

    def check_alive(self, allowed_to_exit: tuple[str, ...] = ()) -> None:
        dead = {n: rc for n, rc in self.dead().items() if not (n in allowed_to_exit and rc == 0)}
        if dead:
            tails = "\n".join(f"--- {n} (exit {rc}) ---\n" + "\n".join(self.output[n][-15:]) for n, rc in dead.items())
            raise GraphError(f"node(s) died: {dead}\n{tails}")

    # -- graph state --------------------------------------------------------------------
    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def wait_until_up(self, expectations: list[TopicExpectation], timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        missing: list[str] = []
        while time.monotonic() < deadline:
            self.check_alive()
            missing = []
            for e in expectations:
                pubs = self.observer.count_publishers(e.topic)
                subs = self.observer.count_subscribers(e.topic)
                if pubs < e.publishers or subs < e.subscribers:
                    missing.append(f"{e.topic} ({pubs}/{e.publishers} pub, {subs}/{e.subscribers} sub)")
            if not missing:
                return
            self.spin(0.1)
        raise GraphError(f"graph not up after {timeout:.0f} s: {', '.join(missing)}")

    def call(self, srv_type: type, name: str, request: object, timeout: float = 10.0) -> object:
        client = self.observer.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise GraphError(f"service {name} not available after {timeout:.0f} s")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.05)
            if not future.done():
                raise GraphError(f"service {name} did not answer within {timeout:.0f} s")
            return future.result()
        finally:
            self.observer.destroy_client(client)

    def publisher(self, msg_type: type, topic: str, qos: int = 10, matched: int = 1, timeout: float = 30.0):
        """A publisher of the runner's own, returned once it has matched ``matched`` subscriptions:
        a message published before the match is lost (seen: the first /cmd_jump of the
        jumping graph, and the planner never planned)."""
        pub = self.observer.create_publisher(msg_type, topic, qos)
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() < matched:
            if time.monotonic() > deadline:
                raise GraphError(
                    f"{topic}: {pub.get_subscription_count()} of {matched} subscriptions matched after {timeout:.0f} s"
                )
            self.spin(0.05)
        return pub

    def subscribe(self, msg_type: type, topic: str, callback: Callable, qos: int = 100):
        return self.observer.create_subscription(msg_type, topic, callback, qos)

    def wait_for_exit(self, name: str, timeout: float, allowed_to_exit: tuple[str, ...] = ()) -> int:
        """Wait for node ``name`` to end by itself (e.g. the sim after its ``duration``)."""
        deadline = time.monotonic() + timeout
        proc = self.processes[name]
        while proc.poll() is None:
            if time.monotonic() > deadline:
                raise GraphError(f"{name} still running after {timeout:.0f} s")
            self.check_alive(allowed_to_exit=(name, *allowed_to_exit))
            self.spin(0.05)
        return proc.returncode

    # -- shutdown ------------------------------------------------------------------------
    def stop(
        self,
        timeout: float = 10.0,
        last: tuple[str, ...] = ("recorder_node",),
        drain: Callable[[Graph], None] | None = None,
    ) -> dict[str, int]:
        """SIGINT every node, escalate to SIGTERM and SIGKILL; return exit statuses.

        The nodes in ``last`` (the recorder) are stopped after the others, once
        ``drain(graph)`` has returned (e.g. the recorder has caught up).
        """
        self._stopping = True
        first = [n for n in self.processes if n not in last]
        self._stop_group(first, timeout)
        if drain is not None:
            try:
                drain(self)
            except GraphError as exc:
                print(f"[graph_runner] {exc}", file=sys.stderr)
        self._stop_group([n for n in self.processes if n in last], timeout)
        for thread in self._threads:
            thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=5.0)
        self.observer.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return {n: p.returncode for n, p in self.processes.items()}

    def _stop_group(self, names: list[str], timeout: float) -> None:
        procs = {n: self.processes[n] for n in names}
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, 5.0)):
            deadline = time.monotonic() + wait
            while any(p.poll() is None for p in procs.values()) and time.monotonic() < deadline:
                time.sleep(0.05)
            stuck = {name: proc for name, proc in procs.items() if proc.poll() is None}
            if stuck and sig == signal.SIGTERM:  # first the node's stack dump, into its own log
                for proc in stuck.values():
                    proc.send_signal(STACK_DUMP_SIGNAL)
                time.sleep(0.5)
            for name, proc in stuck.items():
                if proc.poll() is None:
                    # In the node's own output, so a failure report that shows its tail says so.
                    dumped = f"{STACK_DUMP_SIGNAL.name} (stack dump above), then " if sig == signal.SIGTERM else ""
                    self.output[name].append(
                        f"[graph_runner] still running {wait:.0f} s later: sent {dumped}{sig.name}"
                    )
                    proc.send_signal(sig)
        for proc in procs.values():
            proc.wait()

    def __enter__(self) -> Graph:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if not self._stopping:
            self.stop()
