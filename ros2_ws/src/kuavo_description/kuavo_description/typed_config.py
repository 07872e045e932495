"""Typed configuration: frozen dataclasses built from YAML/ROS-parameter dicts; unknown keys are errors.

ROS-free. Shared by every package (STYLE.md 4: a typo is an error, not a silent default).
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import yaml

T = TypeVar("T")

_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` through libyaml's parser when PyYAML has it (the same types, ≈ 8× faster:
    the trajectory library's index took 0.10 s with the Python parser, 0.012 s with libyaml)."""
    return yaml.load(text, Loader=_YAML_LOADER)


class ConfigError(ValueError):
    """A configuration value is unknown, missing or out of range."""


def from_dict(cls: type[T], raw: dict[str, Any] | None, where: str = "") -> T:
    """Build a (nested) config dataclass from a dict, rejecting unknown keys and wrong types."""
    raw = dict(raw or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(fields))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {where or cls.__name__}; known: {sorted(fields)}")
    kwargs = {}
    for name, value in raw.items():
        f = fields[name]
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if dataclasses.is_dataclass(default):
            kwargs[name] = from_dict(type(default), value, f"{where}{name}.")
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{where}{name} must be true/false, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{where}{name} must be a number, got {value!r}")
            kwargs[name] = float(value)
        elif isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{where}{name} must be an integer, got {value!r}")
            kwargs[name] = value
        else:
            kwargs[name] = type(default)(value)
    return cls(**kwargs)


def flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    """Dataclass -> flat ``{"noise.gyro": 0.005, ...}`` (ROS parameter names)."""
    out = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def dotted(raw: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested plain dict -> flat ``{"noise.gyro": ...}`` (ROS parameter names); inverse of :func:`unflatten`."""
    out = {}
    for key, value in raw.items():
        if isinstance(value, dict):
            out.update(dotted(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten` for plain dicts."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def parse_assignments(items: list[str]) -> dict[str, Any]:
    """Command-line overrides: ``["a=1", "b.c=true"]`` -> ``{"a": 1, "b": {"c": True}}``, each
    value read as YAML.

    Raises:
        ConfigError: an item is not ``FIELD=VALUE`` or its value is not YAML.
    """
    flat = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"expected FIELD=VALUE, got {item!r}")
        try:
            flat[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ConfigError(f"{key.strip()}: {value!r} is not a YAML value ({exc})") from None
    return unflatten(flat)
