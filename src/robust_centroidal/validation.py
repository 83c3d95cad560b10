"""One validation mechanism for every config section: a declarative table of field rules.

A config section is a frozen dataclass deriving from :class:`Section`; each field declares its
default and its rule with :func:`setting` (the table is the dataclass's fields). Constructing the
section checks every field against its rule and stores the normalized value (``"1e4"`` -> 1e4,
lists -> tuples); :meth:`Section.from_dict` builds it from a parsed YAML mapping on top of a base
(default: the defaults) and rejects unknown keys, listing the valid ones. Errors are
:class:`~robust_centroidal.errors.ConfigError` naming the field and what it accepts::

    constraints.mu must be > 0, got -0.3
    unknown key(s) in cost: comm; valid keys: com, linear_momentum, ...

The rules are plain callables ``rule(name, value) -> normalized value`` and are also used on
their own for values that are not dataclass fields (CLI arguments, campaign keys).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from .errors import ConfigError

#: A rule: (qualified field name, value) -> the normalized value, or a ConfigError.
Rule = Callable[[str, Any], Any]


def coerce_number(value: Any) -> Any:
    """``"1e4"`` -> 10000.0 (YAML 1.1 reads exponents without a dot as strings); else unchanged."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _fmt(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def describe_range(
    lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False
) -> str:
    """``"> 0"``, ``">= 0"``, ``"<= 1"``, ``"in (0, 0.5)"``, ``"in [1, 20]"``, or ``""``."""
    if lo is not None and hi is None:
        return f"> {_fmt(lo)}" if lo_open else f">= {_fmt(lo)}"
    if hi is not None and lo is None:
        return f"< {_fmt(hi)}" if hi_open else f"<= {_fmt(hi)}"
    if lo is None:
        return ""
    return f"in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"


def check_range(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a float if it is a finite number in the range, else a ConfigError."""
    value = coerce_number(value)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    bad = (lo is not None and (value <= lo if lo_open else value < lo)) or (
        hi is not None and (value >= hi if hi_open else value > hi)
    )
    if bad:
        rng = describe_range(lo, hi, lo_open, hi_open) + (f" {unit}" if unit else "")
        raise ConfigError(f"{name} must be {rng}, got {value!r}")
    return float(value)


def check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """``value`` if it is an integer (not a bool) in ``[lo, hi]``, else a ConfigError:
    ``n must be an integer >= 1, got 2.5``, ``n must be in [1, 20], got 0``."""
    rng = describe_range(lo, hi)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer {rng}, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        raise ConfigError(f"{name} must be {rng}, got {value!r}")
    return value


def check_choice(name: str, value: Any, options: Sequence[Any]) -> Any:
    if value not in options:
        raise ConfigError(f"{name} must be one of {list(options)}, got {value!r}")
    return value


def check_keys(
    data: Mapping[str, Any], valid: Iterable[str], section: str, kind: str = "key"
) -> None:
    """Reject keys of ``data`` that are not in ``valid``, listing the valid ones."""
    valid = list(valid)
    unknown = sorted(str(k) for k in data if k not in valid)
    if unknown:
        raise ConfigError(
            f"unknown {kind}(s) in {section}: {', '.join(unknown)}; "
            f"valid {kind}s: {', '.join(map(str, valid))}"
        )


def check_mapping(section: str, data: Any) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{section} must be a mapping, got {type(data).__name__}")
    return data


# ------------------------------------------------------------------------------------------
# rules
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Number:
    """A finite real in a range (``unit`` is named in the message). Ints stay ints."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""

    def __call__(self, name: str, value: Any) -> Any:
        lo, hi = self.lo, self.hi
        check_range(name, value, lo, hi, lo_open=self.lo_open, hi_open=self.hi_open, unit=self.unit)
        return coerce_number(value)


@dataclass(frozen=True)
class Integer:
    """An integer (not a bool) in ``[lo, hi]``; ``even`` asks for an even one."""

    lo: int
    hi: int | None = None
    even: bool = False

    def __call__(self, name: str, value: Any) -> int:
        check_int(name, value, self.lo, self.hi)
        if self.even and value % 2:
            raise ConfigError(f"{name} must be even, got {value}")
        return value


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of values."""

    options: tuple[Any, ...]

    def __call__(self, name: str, value: Any) -> Any:
        return check_choice(name, value, self.options)


@dataclass(frozen=True)
class Vector:
    """A fixed number of entries, each checked by ``each``; returned as a tuple.

    With ``labels`` (one per entry, e.g. ``("x", "y", "z")``) an entry is named ``name[x]``.
    """

    n: int
    each: Rule
    labels: tuple[str, ...] = ()

    def __call__(self, name: str, value: Any) -> tuple[Any, ...]:
        if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != self.n:
            what = f" ({', '.join(self.labels)})" if self.labels else ""
            raise ConfigError(f"{name} must have {self.n} entries{what}, got {value!r}")
        names = [f"{name}[{a}]" for a in self.labels] if self.labels else [name] * self.n
        return tuple(self.each(n, v) for n, v in zip(names, value, strict=True))


@dataclass(frozen=True)
class Interval:
    """A pair ``(min, max)`` with both ends in ``[lo, hi]`` and ``min <= max``."""

    lo: float
    hi: float

    def __call__(self, name: str, value: Any) -> tuple[Any, Any]:
        if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
            raise ConfigError(f"{name} must be a pair (min, max), got {value!r}")
        pair = tuple(Number(self.lo, self.hi)(name, v) for v in value)
        if pair[0] > pair[1]:
            raise ConfigError(f"{name} must have min <= max, got {pair}")
        return pair


@dataclass(frozen=True)
class OrNone:
    """``None``, or a value that passes ``rule``."""

    rule: Rule

    def __call__(self, name: str, value: Any) -> Any:
        return None if value is None else self.rule(name, value)


@dataclass(frozen=True)
class Nested:
    """A sub-section: an instance of ``cls`` or a mapping of its fields."""

    cls: type[Section]

    def __call__(self, name: str, value: Any) -> Section:
        return self.cls.from_dict(value)


def setting(
    default: Any = dataclasses.MISSING,
    rule: Rule | None = None,
    factory: Callable[[], Any] | None = None,
) -> Any:
    """A dataclass field with its validation rule (a row of the section's table): a default
    value, or a ``factory`` of one (mutable defaults); a Section default is shared (frozen)."""
    metadata = {"rule": rule} if rule is not None else {}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    if isinstance(default, Section):
        return dataclasses.field(default_factory=lambda: default, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


# ------------------------------------------------------------------------------------------
# sections
# ------------------------------------------------------------------------------------------


class Section:
    """Base of the config sections: frozen dataclasses whose fields carry their rules.

    ``section`` is the prefix of the field names in messages (``"cost"``, ``"scp.qp"``). A
    subclass adds cross-field rules by overriding :meth:`check`.
    """

    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            rule = f.metadata.get("rule")
            if rule is not None:
                value = rule(self._name(f.name), getattr(self, f.name))
                object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Rules that involve several fields (none by default)."""

    @classmethod
    def _name(cls, field: str) -> str:
        return f"{cls.section}.{field}" if cls.section else field

    @classmethod
    def keys(cls) -> list[str]:
        """The field names, in declaration order."""
        return [f.name for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, base: Any = None) -> Any:
        """The section from a parsed mapping: ``base`` (default: the defaults) with the keys of
        ``data`` replaced; a sub-section given as a mapping updates the base's sub-section."""
        if isinstance(data, cls):
            return data
        if data is None:
            return base if base is not None else cls()
        check_mapping(cls.section or cls.__name__, data)
        check_keys(data, cls.keys(), cls.section or cls.__name__)
        values = {} if base is None else {k: getattr(base, k) for k in cls.keys()}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if f.name not in data:
                continue
            value = data[f.name]
            rule = f.metadata.get("rule")
            if isinstance(rule, Nested) and (value is None or isinstance(value, Mapping)):
                value = rule.cls.from_dict(value, values.get(f.name))
            values[f.name] = value
        return cls(**values)
