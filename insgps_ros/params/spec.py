"""Parameter files: ROS 2 params-file YAML, validated against declared specifications.

A file holds ``<node_name>: {ros__parameters: {key: value}}`` (what ``--ros-args --params-file``
takes), so the same file configures a node and the offline CLI. Each consumer declares a list of
:class:`ParamSpec` (name, type, default, unit, description, allowed range); :func:`load_params`
returns the validated values and refuses bad ones with a :class:`ConfigError` naming the file,
the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from insgps_ros.io.errors import DataError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


class ConfigError(DataError):
    """A configuration value is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: type                      # float, int, bool, str, or list (of floats)
    default: Any
    description: str                # with the unit
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None
    length: int | None = None       # for list parameters


def _check(spec: ParamSpec, value: Any, where: str) -> Any:
    def bad(allowed: str) -> ConfigError:
        return ConfigError(f"{where}: key {spec.name!r}: value {value!r} not allowed; {allowed}")

    if spec.type is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise bad("expected a finite number")
    elif spec.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("expected an integer")
    elif spec.type is bool:
        if not isinstance(value, bool):
            raise bad("expected true or false")
    elif spec.type is str:
        if not isinstance(value, str):
            raise bad("expected a string")
    elif spec.type is list:
        if not isinstance(value, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise bad("expected a list of numbers")
        if spec.length is not None and len(value) != spec.length:
            raise bad(f"expected {spec.length} numbers")
        value = [float(v) for v in value]
    if spec.choices is not None and value not in spec.choices:
        raise bad(f"allowed: {', '.join(map(str, spec.choices))}")
    numbers = value if isinstance(value, list) else [value] if isinstance(value, (int, float)) else []
    for v in numbers:
        if spec.minimum is not None and v < spec.minimum:
            raise bad(f"minimum {spec.minimum}")
        if spec.maximum is not None and v > spec.maximum:
            raise bad(f"maximum {spec.maximum}")
    return value


def load_params(path: Path, node_name: str, specs: Sequence[ParamSpec],
                overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Validated parameters of ``node_name`` from ``path``; defaults for keys the file lacks.

    Unknown keys are refused too: a misspelt key would otherwise silently leave its default.
    """
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"{path}: cannot read parameter file: {err}") from err
    section = doc.get(node_name, doc.get("/**", {}))
    if not isinstance(section, dict):
        raise ConfigError(f"{path}: key {node_name!r} must map to 'ros__parameters'")
    raw = section.get("ros__parameters", {}) or {}
    raw = dict(raw, **(overrides or {}))
    by_name = {s.name: s for s in specs}
    unknown = sorted(set(raw) - set(by_name))
    if unknown:
        raise ConfigError(f"{path}: {node_name}: unknown keys {unknown}; known: {sorted(by_name)}")
    out: dict[str, Any] = {}
    for spec in specs:
        value = raw.get(spec.name, spec.default)
        out[spec.name] = _check(spec, value, f"{path}: {node_name}")
    return out


def default_config(name: str) -> Path:
    """Path of a shipped config file, e.g. default_config('motionpak.yaml')."""
    return CONFIG_DIR / name
