"""CasADi functions compiled to C and called through ctypes on NumPy buffers.

ROS-free. Evaluating a CasADi ``Function`` from Python returns ``DM`` objects whose
conversion to NumPy costs ≈ 75 ns per element (25 ms for the MPC's linearisation).
Here the function is generated as C (``Function.generate``), compiled once with the
system C compiler into a cache directory keyed by the source's SHA-256, and called
with pointers into preallocated NumPy arrays: no conversion at all.

Inputs and outputs must be dense (``ca.densify`` the outputs when building the function).
Without a C compiler, :func:`compile_function` raises :class:`CompilerUnavailable`; callers
fall back to plain CasADi evaluation.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np


class CompilerUnavailable(RuntimeError):
    """No C compiler, or compiling the generated code failed (the message says which)."""


def cpu_identity() -> str:
    """The CPU model and its instruction-set flags (/proc/cpuinfo), or the platform's name.

    Part of the cache key of code built with ``-march=native``: a cache carried to another
    CPU (a copied home directory, a Docker image) then compiles anew instead of loading
    instructions that CPU may not have.
    """
    import platform

    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.machine() + " " + platform.processor()
    wanted = ("model name", "flags", "Features", "CPU part")
    return "\n".join(sorted({line.strip() for line in lines if line.split(":")[0].strip() in wanted}))


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kuavo-cdm-mpc" / "casadi"


class CompiledFunction:
    """Callable like the CasADi function it was made from; returns views of reused output buffers."""

    def __init__(self, function: ca.Function, library: Path) -> None:
        self.name = function.name()
        self._lib = ctypes.CDLL(str(library))
        fn = getattr(self._lib, self.name)
        fn.restype = ctypes.c_int
        work = getattr(self._lib, f"{self.name}_work")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        if work(*(ctypes.byref(s) for s in sizes)) != 0:
            raise CompilerUnavailable(f"{self.name}_work failed")
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        self._fn = fn
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        self._arg = (ctypes.POINTER(ctypes.c_double) * max(n_arg, 1))()
        self._res = (ctypes.POINTER(ctypes.c_double) * max(n_res, 1))()
        self._in_shapes = [function.size_in(i) for i in range(function.n_in())]
        self._outputs = []
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"output {i} of {self.name} is sparse; densify it")
            out = np.zeros(function.size_out(i), order="F")
            self._outputs.append(out)
            self._res[i] = out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._inputs: list[np.ndarray] = [np.zeros(0)] * function.n_in()
        self._call = (self._arg, self._res, self._iw.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong)))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for i, (value, shape) in enumerate(zip(args, self._in_shapes, strict=True)):
            a = np.asfortranarray(value, dtype=float)
            if a.size != shape[0] * shape[1]:
                raise ValueError(f"{self.name} input {i}: {a.shape}, expected {shape}")
            self._inputs[i] = a  # keep alive during the call
            self._arg[i] = a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        w = self._w.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if self._fn(self._call[0], self._call[1], self._call[2], w, 0) != 0:
            raise RuntimeError(f"{self.name} failed")
        return self._outputs


def compile_function(function: ca.Function, flags: tuple[str, ...] = ("-O2",)) -> CompiledFunction:
    """Generate, compile (once per source and flags) and load ``function``."""
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{function.name()}.c"
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            function.generate(source.name, {"with_header": False})
        finally:
            os.chdir(cwd)
        library = compile_library(source, function.name(), flags)
    return CompiledFunction(function, library)


def compile_library(source: Path, name: str, flags: tuple[str, ...] = ("-O2",)) -> Path:
    """Compile a C file into a shared library in the cache (keyed by source and flags, and the CPU
    with ``-march=native``); its path."""
    compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if compiler is None:
        raise CompilerUnavailable("no C compiler (cc/gcc) on PATH")
    text = Path(source).read_bytes()
    key = " ".join(flags) + ("\n" + cpu_identity() if "-march=native" in flags else "")
    digest = hashlib.sha256(text + key.encode()).hexdigest()[:16]
    directory = cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    library = directory / f"{name}-{digest}.so"
    if not library.exists():
        partial = directory / f".{library.name}.{os.getpid()}"
        result = subprocess.run(
            [compiler, *flags, "-shared", "-fPIC", str(source), "-o", str(partial), "-lm"],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            raise CompilerUnavailable(f"compiling {name} failed: {result.stderr[:500]}")
        partial.replace(library)  # atomic: concurrent processes never load a half-written file
    return library
