"""Gripper descriptions: the YAML schema, strict loading and the shipped grippers.

A gripper is a thumb plus 1 to 4 opposing fingers. Each finger's aperture range is its signed
offset, in metres, along the object's major axis relative to the thumb (see docs/grippers.md).
"""

from __future__ import annotations

import logging
import math
import numbers
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError
from .params import TERM_NAMES, RankingWeights

__all__ = ["FingerSpec", "GripperSpec", "load_gripper", "list_grippers", "gripper_from_dict"]

log = logging.getLogger(__name__)

MIN_FINGERS = 2  # counting the thumb
MAX_FINGERS = 5
_TOP_KEYS = {"name", "description", "tip_size_mm", "max_opening_m", "thumb", "fingers", "friction", "weights", "source"}
_REQUIRED = {"name", "tip_size_mm", "max_opening_m", "thumb", "fingers"}
_FINGER_KEYS = {"name", "aperture_m"}
_THUMB_KEYS = {"name"}


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (the safe loader keeps
    the last silently)."""


def _unique_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":  # ``<<: *anchor``: merged by construct_mapping
            continue
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:  # an unhashable key: the constructor below says so
            break
        if duplicate:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)
# YAML 1.2 floats that YAML 1.1 reads as strings: 1e-3, 6E2 (no dot, or an unsigned exponent)
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"), list("-+0123456789.")
)


def strict_yaml(text: str) -> Any:
    """Parse YAML text like ``yaml.safe_load``, but a key given twice in a mapping is an error."""
    return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass


@dataclass(frozen=True)
class FingerSpec:
    """One opposing finger: its name and aperture range (lo <= hi), metres along the major axis."""

    name: str
    aperture_lo: float
    aperture_hi: float

    @property
    def aperture_mid(self) -> float:
        return 0.5 * (self.aperture_lo + self.aperture_hi)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "aperture_m": [self.aperture_lo, self.aperture_hi]}


@dataclass(frozen=True)
class GripperSpec:
    """A validated gripper. ``fingers`` excludes the thumb; ``n_fingers`` counts it."""

    name: str
    description: str
    tip_size_mm: float
    max_opening_m: float
    thumb_name: str
    fingers: tuple[FingerSpec, ...]
    friction: float = 0.5
    weights: RankingWeights | None = None
    source: str = ""  # where the definition came from (file path or "<dict>")

    @property
    def n_fingers(self) -> int:
        return 1 + len(self.fingers)

    @property
    def tip_size_m(self) -> float:
        return self.tip_size_mm / 1000.0

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "tip_size_mm": self.tip_size_mm,
            "max_opening_m": self.max_opening_m,
            "friction": self.friction,
            "thumb": {"name": self.thumb_name},
            "fingers": [f.to_dict() for f in self.fingers],
        }
        if self.weights is not None:
            out["weights"] = self.weights.to_dict()
        return out


def _shipped_dir() -> Path:
    """The folder of shipped gripper YAMLs (installed package data, or the source tree)."""
    try:
        path = Path(str(resources.files("geograspevo.grippers")))
        if path.is_dir() and any(path.glob("*.yaml")):
            return path
    except (ModuleNotFoundError, TypeError):
        pass
    return Path(__file__).resolve().parent.parent / "grippers"


def list_grippers() -> list[str]:
    """Names of the shipped grippers, sorted."""
    return sorted(p.stem for p in _shipped_dir().glob("*.yaml"))


def load_gripper(name_or_path: str | Path | dict | GripperSpec) -> GripperSpec:
    """Load a gripper from a shipped name, a YAML path or a dict, validating every key.

    Raises
    ------
    ConfigError
        Unknown name, unreadable or malformed YAML, unknown/missing keys, wrong types,
        non-positive sizes, a finger count outside 2..5 or apertures that cannot fit.
    """
    if isinstance(name_or_path, GripperSpec):
        return name_or_path
    if isinstance(name_or_path, dict):
        return gripper_from_dict(name_or_path, source="<dict>")
    text = str(name_or_path)
    if not text.strip():
        raise ConfigError("empty gripper name", hint="one of: " + ", ".join(list_grippers()) + ", or a path to a YAML file")
    path = Path(text)
    if not (path.suffix in (".yaml", ".yml") or path.exists() or "/" in text):
        shipped = _shipped_dir() / f"{text}.yaml"
        if not shipped.is_file():
            raise ConfigError(
                f"unknown gripper {text!r}",
                hint="one of: " + ", ".join(list_grippers()) + ", or a path to a YAML file",
            )
        path = shipped
    if not path.exists():
        raise ConfigError("no such file", source=str(path))
    if path.is_dir():
        raise ConfigError("is a directory, expected a gripper YAML file", source=str(path))
    if not path.is_file():  # a FIFO or a device would block or never end
        raise ConfigError("not a regular file", source=str(path))
    try:
        raw = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read: {err}", source=str(path)) from None
    try:
        data = strict_yaml(raw)
    except ValueError as err:  # e.g. an integer of more than 4300 digits
        raise ConfigError(f"not valid YAML: {str(err).splitlines()[0][:80]}", source=str(path)) from None
    except RecursionError:
        raise ConfigError("not valid YAML: nested too deeply", source=str(path)) from None
    except yaml.YAMLError as err:
        where = getattr(err, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        what = f": {err.problem}" if str(getattr(err, "problem", "")).startswith("duplicate key") else ""
        raise ConfigError(f"not valid YAML{line}{what}", source=str(path)) from None
    return gripper_from_dict(data, source=str(path))


def _number(value: Any, key: str, source: str, positive: bool = False) -> float:
    try:
        number = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
    except OverflowError:  # an integer too large for a float
        number = math.inf
    if not math.isfinite(number):
        if isinstance(value, numbers.Integral) and not isinstance(value, bool) and int(value).bit_length() > 64:
            shown = f"an integer of {int(value).bit_length()} bits"  # repr() refuses over 4300 digits
        else:
            shown = repr(value) if len(repr(value)) <= 40 else repr(value)[:37] + "..."
        raise ConfigError(f"{key}: expected a finite number, got {shown}", source=source)
    if positive and number <= 0:
        raise ConfigError(f"{key}: expected a positive number, got {value!r}", source=source)
    return number


def _string(value: Any, key: str, source: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{key}: expected a non-empty string, got {value!r}", source=source)
    return value


def _check_keys(data: Any, allowed: set[str], required: set[str], key: str, source: str) -> None:
    if not isinstance(data, dict):
        raise ConfigError(f"{key or 'top level'}: expected a mapping, got {type(data).__name__}", source=source)
    prefix = f"{key}." if key else ""
    unknown = sorted(str(k) for k in set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key", source=source, hint="allowed: " + ", ".join(sorted(allowed))
        )
    missing = sorted(required - set(data))
    if missing:
        raise ConfigError(f"{prefix}{missing[0]}: missing required key", source=source)


def gripper_from_dict(data: Any, source: str = "<dict>") -> GripperSpec:
    """Validate a parsed gripper mapping (see docs/grippers.md) and build a :class:`GripperSpec`."""
    _check_keys(data, _TOP_KEYS, _REQUIRED, "", source)
    name = _string(data["name"], "name", source)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description: expected a string, got {description!r}", source=source)
    tip_mm = _number(data["tip_size_mm"], "tip_size_mm", source, positive=True)
    max_open = _number(data["max_opening_m"], "max_opening_m", source, positive=True)
    if not 1.0 <= tip_mm <= 200:
        raise ConfigError(f"tip_size_mm: {tip_mm} mm is implausible (expected 1 to 200 mm)", source=source)
    if max_open > 2.0:
        raise ConfigError(f"max_opening_m: {max_open} m is implausible (expected metres, up to 2)", source=source)
    friction = _number(data.get("friction", 0.5), "friction", source, positive=True)
    if friction > 5:
        raise ConfigError(f"friction: {friction} is implausible (expected about 0.1 to 2)", source=source)
    _check_keys(data["thumb"], _THUMB_KEYS, _THUMB_KEYS, "thumb", source)
    thumb_name = _string(data["thumb"]["name"], "thumb.name", source)

    fingers_raw = data["fingers"]
    if not isinstance(fingers_raw, list):
        raise ConfigError(f"fingers: expected a list, got {type(fingers_raw).__name__}", source=source)
    n_total = 1 + len(fingers_raw)
    if not MIN_FINGERS <= n_total <= MAX_FINGERS:
        raise ConfigError(
            f"fingers: {n_total} fingers counting the thumb, expected {MIN_FINGERS} to {MAX_FINGERS}",
            source=source,
        )
    fingers = []
    for i, raw in enumerate(fingers_raw):
        key = f"fingers[{i}]"
        _check_keys(raw, _FINGER_KEYS, _FINGER_KEYS, key, source)
        fname = _string(raw["name"], f"{key}.name", source)
        ap = raw["aperture_m"]
        if not isinstance(ap, list) or len(ap) != 2:
            raise ConfigError(f"{key}.aperture_m: expected a list of 2 numbers, got {ap!r}", source=source)
        a0 = _number(ap[0], f"{key}.aperture_m[0]", source)
        a1 = _number(ap[1], f"{key}.aperture_m[1]", source)
        lo, hi = min(a0, a1), max(a0, a1)
        if max(abs(lo), abs(hi)) > max_open:
            raise ConfigError(
                f"{key}.aperture_m: offset {max(abs(lo), abs(hi))} m exceeds max_opening_m {max_open} m",
                source=source,
            )
        fingers.append(FingerSpec(fname, lo, hi))
    names = [thumb_name] + [f.name for f in fingers]
    if len(set(names)) != len(names):
        raise ConfigError("fingers: finger names must be unique (the thumb's included)", source=source)
    # Fingers sit side by side along the major axis, in the order of their ranges: two neighbours
    # must be placeable at least one tip diameter apart, or the hand cannot close.
    ordered = sorted(fingers, key=lambda f: (f.aperture_mid, f.aperture_lo))
    for left, right in zip(ordered, ordered[1:]):
        if right.aperture_hi - left.aperture_lo < tip_mm / 1000.0 - 1e-9:
            raise ConfigError(
                f"fingers: apertures of {left.name!r} {[left.aperture_lo, left.aperture_hi]} and "
                f"{right.name!r} {[right.aperture_lo, right.aperture_hi]} cannot be {tip_mm} mm "
                "(one tip) apart: the fingers cannot all fit",
                source=source,
            )
    weights = None
    if "weights" in data:
        _check_keys(data["weights"], set(TERM_NAMES), set(), "weights", source)
        values = {k: _number(v, f"weights.{k}", source) for k, v in data["weights"].items()}
        try:
            weights = RankingWeights(**values)
        except ConfigError as err:
            raise ConfigError(err.message, source=source) from None
    if "source" in data and not isinstance(data["source"], str):
        raise ConfigError("source: expected a string", source=source)
    return GripperSpec(
        name=name,
        description=description,
        tip_size_mm=tip_mm,
        max_opening_m=max_open,
        thumb_name=thumb_name,
        fingers=tuple(fingers),
        friction=friction,
        weights=weights,
        source=source,
    )
