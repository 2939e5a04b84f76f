"""Validated dataclass configs, one per stage, saved next to every output they produce.

A stage config is a frozen dataclass deriving from :class:`StageConfig`; it validates in
``validate()`` (called from ``__post_init__``), round-trips through ``to_dict`` /
``from_dict`` (unknown keys are an error, naming the key) and JSON.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from typing import Any, TypeVar

from gpnet.errors import ConfigError

C = TypeVar("C", bound="StageConfig")


def _plain(value: Any) -> Any:
    """Convert tuples and nested dataclasses to JSON-compatible values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # A config may leave out fields that are at a default which changes nothing (so that
        # adding such a field keeps older configs' JSON and hashes): ``_omitted_fields()``.
        omitted = value._omitted_fields() if hasattr(value, "_omitted_fields") else ()
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.name not in omitted}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _is_tuple_hint(hint: Any) -> bool:
    return hint is tuple or typing.get_origin(hint) is tuple


@dataclasses.dataclass(frozen=True)
class StageConfig:
    """Base class of stage configs: validation, dict and JSON round trips."""

    def __post_init__(self) -> None:
        self._check_nested()
        self.validate()

    @classmethod
    def _nested_fields(cls) -> dict[str, type]:
        """``{field: StageConfig subclass}`` of the fields holding a nested stage config."""
        cached = cls.__dict__.get("_nested_cache")
        if cached is None:
            try:
                hints = typing.get_type_hints(cls)
            except Exception:  # an unresolvable annotation: nothing to check
                hints = {}
            cached = {f.name: hints[f.name] for f in dataclasses.fields(cls)
                      if isinstance(hints.get(f.name), type) and issubclass(hints[f.name], StageConfig)}
            setattr(cls, "_nested_cache", cached)
        return cached

    def _check_nested(self) -> None:
        """A nested stage config must be one (``"sampling": null`` in a JSON file is not)."""
        for name, kind in self._nested_fields().items():
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise ConfigError(f"{type(self).__name__}: {name} must be a mapping of {kind.__name__} settings, "
                                  f"got {'null' if value is None else type(value).__name__}")

    def validate(self) -> None:  # overridden by stages; the base has nothing to check
        """Raise :class:`ConfigError` naming the first invalid field."""

    def to_dict(self) -> dict[str, Any]:
        return _plain(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls: type[C], data: dict[str, Any]) -> C:
        if not isinstance(data, dict):
            raise ConfigError(f"{cls.__name__}: expected a mapping, got {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ConfigError(f"{cls.__name__}: unknown key(s) {', '.join(unknown)}")
        hints = typing.get_type_hints(cls)
        kwargs = {}
        for name, value in data.items():
            hint = hints.get(name)
            if isinstance(hint, type) and issubclass(hint, StageConfig) and isinstance(value, dict):
                value = hint.from_dict(value)  # nested stage config
            elif isinstance(value, list) and _is_tuple_hint(hint):
                value = tuple(tuple(v) if isinstance(v, list) else v for v in value)
            kwargs[name] = value
        try:
            return cls(**kwargs)
        except TypeError as exc:  # missing required fields
            raise ConfigError(f"{cls.__name__}: {exc}") from None

    @classmethod
    def from_json(cls: type[C], text: str) -> C:
        try:
            return cls.from_dict(json.loads(text))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{cls.__name__}: invalid JSON ({exc})") from None

    def replace(self: C, **changes: Any) -> C:
        return dataclasses.replace(self, **changes)

    def sha256(self) -> str:
        """A content hash of the resolved config (a cache key)."""
        import hashlib

        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def deep_tuples(data: Any) -> Any:
    """A config mapping with nested lists (as JSON gives them back) turned into tuples, for
    ``from_dict`` of configs whose fields are nested tuples."""
    def deep(v):
        return tuple(deep(x) for x in v) if isinstance(v, (list, tuple)) else v
    return {k: deep(v) for k, v in data.items()} if isinstance(data, dict) else data


def require(condition: bool, owner: str, message: str) -> None:
    """Raise ``ConfigError('owner: message')`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(f"{owner}: {message}")


def require_positive(owner: str, **values: float) -> None:
    """Each named value must be a finite number > 0."""
    for name, value in values.items():
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        require(ok and math.isfinite(value) and value > 0, owner, f"{name} must be > 0, got {value!r}")


def require_non_negative(owner: str, **values: float) -> None:
    """Each named value must be a finite number >= 0."""
    for name, value in values.items():
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        require(ok and math.isfinite(value) and value >= 0, owner, f"{name} must be >= 0, got {value!r}")


def size_text(n_bytes: float) -> str:
    """``"41.6 GB"`` / ``"52 MB"``: a memory or disk estimate for a message."""
    return f"{n_bytes / 1e9:,.1f} GB" if n_bytes >= 1e8 else f"{n_bytes / 1e6:,.0f} MB"


def duration_text(seconds: float) -> str:
    """``"12 s"`` / ``"7 minutes"`` / ``"1.1 hours"`` / ``"4,630 days"``: a time estimate for a message."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{seconds / 60:,.0f} minutes"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:,.1f} hours"
    return f"{seconds / 86400:,.0f} days"
