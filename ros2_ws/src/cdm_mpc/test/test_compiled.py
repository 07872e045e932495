"""Compiled CasADi functions return what CasADi's own evaluator returns; no compiler means a clear error."""

import casadi as ca
import numpy as np
import pytest

from cdm_mpc import compiled
from cdm_mpc.compiled import CompilerUnavailable, compile_function


def test_compiled_equals_casadi(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    f = ca.Function("f", [x, y], [ca.densify(ca.jacobian(ca.sin(x) * y[0], x)), ca.densify(ca.vertcat(x * y[1], y))])
    fm = f.map(7)
    c = compile_function(fm)
    rng = np.random.default_rng(0)
    for _ in range(3):
        a, b = rng.normal(size=(3, 7)), rng.normal(size=(2, 7))
        for got, want in zip(c(a, b), fm(a, b), strict=True):
            np.testing.assert_allclose(got, want.full(), atol=1e-14)
    assert len(list((tmp_path / "kuavo-cdm-mpc" / "casadi").glob("*.so"))) == 1
    compile_function(fm)  # cached: no second library
    assert len(list((tmp_path / "kuavo-cdm-mpc" / "casadi").glob("*.so"))) == 1


def test_wrong_input_size_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    x = ca.SX.sym("x", 2)
    c = compile_function(ca.Function("g", [x], [2 * x]))
    with pytest.raises(ValueError, match="expected"):
        c(np.zeros(3))


def test_no_compiler_is_reported(monkeypatch):
    monkeypatch.setattr(compiled.shutil, "which", lambda name: None)
    x = ca.SX.sym("x", 2)
    with pytest.raises(CompilerUnavailable, match="no C compiler"):
        compile_function(ca.Function("h", [x], [2 * x]))
