"""ROS-layer helpers shared by the nodes: QoS profiles, typed config <-> ROS parameters, diagnostics,
and the spin/main boilerplate.

Part of the thin ROS layer (like the ``*_node.py`` files): it imports rclpy.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.context import Context
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from kuavo_description.typed_config import ConfigError, flatten, from_dict, unflatten

T = TypeVar("T")

STREAM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Sensor/command streams: reliable with a deep history, so a consumer that lags (2 cores,
several Python processes) is delayed, never silently dropped."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""/robot_description and other once-published state: late joiners get the last message."""


class GraphNode(Node):
    """The base of this project's nodes: a ``Node`` whose publishers and subscriptions carry no
    QoS event handlers (unless a caller passes ``event_callbacks``).

    rclpy gives every publisher and subscription two by default (incompatible QoS, incompatible
    type), each a waitable of the executor. Twice a node of the graph hung at the end of a run
    inside the events executor, in such a handler's ``__exit__`` (a C call; ``ik_node``, then
    ``wbc_node``, both stack dumps), deaf to SIGINT and SIGTERM until SIGKILL. Without the
    handlers the executor has no such waitable. What they reported, a writer whose QoS a reader
    cannot match, shows in /diagnostics instead: ``publishers:<topic>`` stays 0
    (:func:`diagnostic`), and the graph runner waits for every expected match.
    """

    def create_publisher(self, *args, event_callbacks: PublisherEventCallbacks | None = None, **kwargs):
        quiet = event_callbacks or PublisherEventCallbacks(use_default_callbacks=False)
        return super().create_publisher(*args, event_callbacks=quiet, **kwargs)

    def create_subscription(self, *args, event_callbacks: SubscriptionEventCallbacks | None = None, **kwargs):
        quiet = event_callbacks or SubscriptionEventCallbacks(use_default_callbacks=False)
        return super().create_subscription(*args, event_callbacks=quiet, **kwargs)


def declare_config(node: Node, cls: type[T], prefix: str = "", exclude: tuple[str, ...] = ()) -> T:
    """Declare one parameter per (nested) field of ``cls`` and build the config from their values.

    A value of the wrong type or out of range raises :class:`ConfigError` naming the parameter.
    Names are ``prefix + field`` with nested dataclasses dotted (``noise.gyro``). The fields
    named in ``exclude`` (and everything under them) get no parameter and keep their defaults:
    the node sets them from parameters of its own.
    """
    defaults = {
        name: value
        for name, value in flatten(cls()).items()
        if not any(name == f or name.startswith(f + ".") for f in exclude)
    }
    for name, default in defaults.items():
        node.declare_parameter(
            prefix + name, default, ParameterDescriptor(description=_field_doc(cls, name), read_only=True)
        )
    values = {name: node.get_parameter(prefix + name).value for name in defaults}
    return from_dict(cls, unflatten(values), prefix)


def _field_doc(cls: type, dotted: str) -> str:
    """The attribute line of the dataclass docstring, for the parameter descriptor."""
    *parents, leaf = dotted.split(".")
    for p in parents:
        cls = type(getattr(cls(), p))
    doc = cls.__doc__ or ""
    for line in doc.splitlines():
        if line.strip().startswith(f"{leaf}:"):
            return line.strip()
    return leaf


MATCHED = "publishers:"
"""The key prefix of :func:`diagnostic`'s matched-publisher counts, one per subscribed topic."""


def matched_publishers(status: DiagnosticStatus) -> dict[str, int]:
    """{topic: publishers its subscription has matched} of a :func:`diagnostic` status."""
    return {kv.key.removeprefix(MATCHED): int(kv.value) for kv in status.values if kv.key.startswith(MATCHED)}


def diagnostic(node: Node, level: bytes, message: str, values: dict[str, Any]) -> DiagnosticArray:
    """One DiagnosticStatus named after the node, stamped with the node clock.

    Besides ``values`` it carries ``publishers:<topic>``, the publishers each of the node's
    subscriptions has matched: a reliable writer drops what it sends before the match, so a
    lockstep runner starts the clock only once every reader has matched its writers.
    """
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(level=level, name=node.get_name(), message=message, hardware_id="kuavo")
    matched = {f"{MATCHED}{sub.topic_name}": sub.get_publisher_count() for sub in node.subscriptions}
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in {**values, **matched}.items()]
    array.status = [status]
    return array


EXECUTOR_ENV = "KUAVO_EXECUTOR"
"""Environment variable naming the nodes' executor: ``events`` (the default) or ``single``."""


def make_executor(context: Context | None = None, kind: str | None = None) -> Executor:
    """The executor every node spins (the graph runner asks for the single-threaded one):
    rclpy's ``EventsExecutor`` where the installed rclpy has it (Jazzy's 7.1 does, under
    ``rclpy.experimental``), else the
    ``SingleThreadedExecutor``; ``KUAVO_EXECUTOR=single`` picks the latter anyway, and so does
    ``kind="single"`` (``kind`` overrides the environment).

    The events executor dispatches from C++ instead of rebuilding a wait set in Python for
    every message; the lockstep graph, whose rate rclpy's per-message cost limits, ran ≈ 1.5×
    faster with it (README, benchmarks). Spin it with :meth:`spin_once` in a loop: its
    ``spin()`` ran no timers and ignored SIGINT in rclpy 7.1.5. No node creates entities in a
    timer callback: the recorder did (a subscription per topic as it appeared) and stalled on
    the events executor once in 16 graph tests, in ``spin_once`` and deaf to SIGINT; it now
    discovers from its own loop (:meth:`kuavo_sim_bridge.recorder_node.RecorderNode.run`).
    """
    choice = kind or os.environ.get(EXECUTOR_ENV, "events")
    if choice not in ("events", "single"):
        raise ValueError(f"the executor must be 'events' or 'single' ({EXECUTOR_ENV}), got {choice!r}")
    if choice == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


_STOP = threading.Event()


def running() -> bool:
    """False once the node has been asked to stop (SIGINT/SIGTERM under :func:`run_node`) or
    its context has shut down: the condition of every node's loop."""
    return not _STOP.is_set() and rclpy.ok()


def request_stop(_signum: int | None = None, _frame: object = None) -> None:
    """Ask the node's loop to end (:func:`run_node`'s SIGINT and SIGTERM handler)."""
    _STOP.set()


def spin(node: Node, executor: Executor) -> None:
    """Spin until :func:`running` is False, one ``spin_once`` at a time."""
    while running():
        executor.spin_once(timeout_sec=0.1)


STACK_DUMP_SIGNAL = signal.SIGUSR1
"""A node prints every thread's Python stack on this signal (:func:`enable_stack_dump`)."""


def enable_stack_dump() -> None:
    """On :data:`STACK_DUMP_SIGNAL` print every thread's Python stack to stderr (``faulthandler``:
    it works while the main thread is blocked in C code). The graph runner sends it to a node
    still running 10 s after SIGINT, before SIGTERM, so the node's log says where it hung."""
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)


TEARDOWN_TIMEOUT = 5.0
"""[s] a node whose clean-up (``destroy_node``, ``rclpy.try_shutdown``) takes longer prints every
thread's stack and exits with status 1 (:func:`run_node`)."""


def run_node(
    node_class: type[Node],
    args: list[str] | None = None,
    on_exit: Callable[[Node], None] | None = None,
    run: Callable[[Node, Executor], None] = spin,
) -> None:
    """The Jazzy ``main``: init, construct, ``run(node, executor)`` (default :func:`spin`, on
    :func:`make_executor`) until SIGINT/SIGTERM, ``on_exit(node)``, clean up.

    rclpy can raise ``RCLError`` ("context is not valid") instead of
    ``ExternalShutdownException`` when a signal shuts the context down while the
    executor builds its wait set; that is a shutdown, not a failure.

    The clean-up after ``on_exit`` is bounded by :data:`TEARDOWN_TIMEOUT`: ``wbc_node`` once hung
    in rclpy's ``Node.destroy_node``, inside the C call ``destroy_when_not_in_use`` (with its
    executor shut down first, a teardown order since backed out), where Python's SIGINT and
    SIGTERM handlers never run, until SIGKILL. Past the bound ``faulthandler`` prints every
    thread's stack to stderr and ends the process with status 1: a hung exit is reported as a
    failure, with where it hung, instead of needing ``kill -9``.

    SIGINT and SIGTERM only ask the loop to end (:func:`request_stop`; a ``run`` loops while
    :func:`running`): the clean-up then runs in this thread, after the executor's last
    ``spin_once`` has returned. rclpy's own handlers shut the context down from the signal
    instead, while the executor may be dispatching; an ``ik_node`` once hung that way at the
    end of a graph run, deaf to SIGTERM, inside the events executor (a QoS event handler's
    ``__exit__``, its stack dump), until SIGKILL.

    After a clean-up that returned, the process ends here (``os._exit(0)``, stdout and stderr
    flushed): what is left is freeing rclpy's objects, and an ``ik_node`` once hung there, after
    the bounded clean-up, with ``main`` as its only Python frame (a CI run on 12-23, its stack
    dump), deaf to SIGTERM until SIGKILL. An exception still ends the process the usual way.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    enable_stack_dump()
    node = None
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        run(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
    finally:
        if node is not None and on_exit is not None:
            on_exit(node)  # the node's own last work (a bag's index, a summary): not bounded
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT, exit=True)
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            faulthandler.cancel_dump_traceback_later()
    _exit_without_destructors()


def _exit_without_destructors() -> None:
    """Exit 0 now, without running the remaining objects' finalisers (:func:`run_node`)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    os._exit(0)


class ReasonLog:
    """Log every distinct rejection reason, each at most once per ``period`` seconds.

    Garbage arriving at 500 Hz must not flood the log, but a new kind of
    problem is always reported (the reason's text up to its first digit is the key).
    """

    def __init__(self, node: Node, period: float = 1.0) -> None:
        self.node = node
        self.period = period
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def warn(self, what: str, reason: str) -> None:
        key = what + ":" + "".join(ch for ch in reason[:60] if not ch.isdigit())
        now = time.monotonic()
        if now - self.last.get(key, -1e9) >= self.period:
            extra = self.suppressed.pop(key, 0)
            suffix = f" ({extra} more like it suppressed)" if extra else ""
            self.node.get_logger().warning(f"rejected {what}: {reason}{suffix}")
            self.last[key] = now
        else:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


__all__ = [
    "LATCHED_QOS",
    "STREAM_QOS",
    "ConfigError",
    "ReasonLog",
    "declare_config",
    "diagnostic",
    "request_stop",
    "run_node",
    "running",
    "spin",
]
