"""Typed scene parameters with units and validated ranges.

A scene declares a :class:`ParamSpec`; user input (``--set name=value`` strings or
Python values) is resolved against it *before* anything is rendered or run, so a
mistake is reported with the parameter's name, its value and what is allowed.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from dpmval.errors import ParameterError

Vector = tuple[float, float, float]


@dataclass(frozen=True)
class Param:
    """One parameter: its type, unit, default and allowed range.

    ``low``/``high`` bound the value; ``low_open``/``high_open`` make that bound exclusive.
    ``kind`` is one of ``float``, ``int``, ``bool``, ``str`` or ``"vector"`` (3 floats).
    """

    name: str
    default: Any
    unit: str = ""
    doc: str = ""
    kind: Any = float
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[Any, ...] | None = None
    optional: bool = False  # None is an allowed value (e.g. "derive from another parameter")

    def allowed(self) -> str:
        """Human-readable description of the allowed values."""
        if self.choices is not None:
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        elif self.kind == "vector":
            text = "a vector of 3 finite numbers, e.g. (1 0 0) or 1,0,0"
        elif self.kind is bool:
            text = "true or false"
        else:
            kind = {float: "a finite number", int: "an integer", str: "text"}[self.kind]
            lo = hi = ""
            if self.low is not None:
                lo = f"{'>' if self.low_open else '>='} {self.low:g}"
            if self.high is not None:
                hi = f"{'<' if self.high_open else '<='} {self.high:g}"
            bounds = " and ".join(b for b in (lo, hi) if b)
            text = kind + (f" {bounds}" if bounds else "")
        if self.unit:
            text += f" [{self.unit}]"
        if self.optional:
            text += " (or none)"
        return text

    def coerce(self, value: Any) -> Any:
        """Convert ``value`` (possibly a string from the command line) and check its range."""
        if self.optional and (value is None or (isinstance(value, str)
                                                and value.strip().lower() in ("none", ""))):
            return None
        try:
            out = self._convert(value)
        except (TypeError, ValueError):
            raise ParameterError(self.name, value, self.allowed()) from None
        if self.choices is not None and out not in self.choices:
            raise ParameterError(self.name, value, self.allowed())
        if self.kind in (float, int):
            if isinstance(out, float) and not math.isfinite(out):
                raise ParameterError(self.name, value, self.allowed())
            if self.low is not None and (out < self.low or (self.low_open and out == self.low)):
                raise ParameterError(self.name, value, self.allowed())
            if self.high is not None and (out > self.high or (self.high_open and out == self.high)):
                raise ParameterError(self.name, value, self.allowed())
        return out

    def _convert(self, value: Any) -> Any:
        if self.kind == "vector":
            if isinstance(value, str):
                parts = value.replace("(", " ").replace(")", " ").replace(",", " ").split()
            else:
                parts = list(value)
            if len(parts) != 3:
                raise ValueError("need 3 components")
            vec = tuple(float(p) for p in parts)
            if not all(math.isfinite(c) for c in vec):
                raise ValueError("non-finite")
            return vec
        if self.kind is bool:
            if isinstance(value, bool):
                return value
            if isinstance(value, str) and value.strip().lower() in ("1", "true", "yes", "on"):
                return True
            if isinstance(value, str) and value.strip().lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError("not a boolean")
        if self.kind is int:
            if isinstance(value, bool):
                raise ValueError("bool is not int")
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError("not an integer")
                return int(value)
            if isinstance(value, str):
                f = float(value)
                if not f.is_integer():
                    raise ValueError("not an integer")
                return int(f)
            return int(value)
        if self.kind is float:
            if isinstance(value, bool):
                raise ValueError("bool is not a number")
            return float(value)
        return str(value)


@dataclass(frozen=True)
class ParamSpec:
    """An ordered set of :class:`Param`; resolves overrides into a complete, checked dict."""

    params: tuple[Param, ...]
    _index: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {p.name: p for p in self.params})

    def __getitem__(self, name: str) -> Param:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params}

    def resolve(self, *layers: Mapping[str, Any]) -> dict[str, Any]:
        """Defaults, then each layer in turn (profile, then user ``--set``), all checked."""
        values = self.defaults()
        for layer in layers:
            for name, value in layer.items():
                if name not in self._index:
                    close = difflib.get_close_matches(name, self.names(), n=3)
                    hint = f"; did you mean {', '.join(close)}?" if close else ""
                    raise ParameterError(
                        name, value, "a known parameter name" + hint
                        + f" (known: {', '.join(self.names())})")
                values[name] = value
        return {name: self._index[name].coerce(v) for name, v in values.items()}


def parse_assignments(items: Iterable[str]) -> dict[str, str]:
    """Turn ``["a=1", "b=(0 0 1)"]`` into ``{"a": "1", "b": "(0 0 1)"}``."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError(item, item, "an assignment of the form name=value")
        out[name.strip()] = value.strip()
    return out
