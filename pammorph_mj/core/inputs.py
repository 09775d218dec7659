"""The validation layer for every value that enters from outside: ``--set``/``--grid`` values,
experiment definitions, data-file fields and environment arguments.

A field is described by a small spec (:class:`Num`, :class:`Str`, :class:`Bool`,
:class:`ListOf`, :class:`TableOf`); :func:`check` returns the value normalised (an integer given
for a real field becomes a float) or raises :class:`~pammorph_mj.core.errors.ParameterError` with one
line naming where the value came from (an option or a file and table), the field, the value and
what is allowed. Rules the specs cannot say (min < max, a supply within the PAM table) are plain
functions of the whole parameter dict that raise the same way.

Types are strict: a bool is not a number, an integer field refuses 7.9 (and 8.0), a real field
refuses ``nan`` and ``inf``, a list or table must not be empty, a string must not be empty.
A field without a spec is checked against the type of its default (the value in the
definition), so no value of a surprising type reaches a runner.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from typing import Any, Callable, Mapping, Sequence

from pammorph_mj.core.errors import ParameterError


def _fmt(value) -> str:
    try:
        text = repr(value)
    except ValueError:   # an integer too long to print
        return "<an integer of more than 4300 digits>"
    return text if len(text) <= 60 else text[:57] + "..."


def _bound(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


class Spec:
    """Base of the field specs: ``check(value, name, where)`` returns the normalised value."""

    def check(self, value, name: str, where: str):  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError

    def _fail(self, value, name, where, why=None):
        prefix = f"{where}: " if where else ""
        raise ParameterError(f"{prefix}{name}={_fmt(value)} {why or 'is not allowed'}; allowed: {self.describe()}")


@dataclasses.dataclass(frozen=True)
class Num(Spec):
    """A real (or, with ``integer=True``, an integer) number in [lo, hi]; bools refused."""

    lo: float = -math.inf
    hi: float = math.inf
    integer: bool = False
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""

    def describe(self) -> str:
        kind = "an integer" if self.integer else "a finite number"
        lb = "(" if self.lo_open else "["
        hb = ")" if self.hi_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.lo) and math.isinf(self.hi):
            return kind + unit
        return f"{kind} in {lb}{_bound(self.lo)}, {_bound(self.hi)}{hb}{unit}"

    def check(self, value, name, where):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self._fail(value, name, where, "is not a number")
        given = value
        if self.integer:
            if not isinstance(value, int):
                self._fail(given, name, where, "is not an integer")
        else:
            if not math.isfinite(value):
                self._fail(given, name, where, "is not finite")
            value = float(value)
        if (value <= self.lo if self.lo_open else value < self.lo) or \
                (value >= self.hi if self.hi_open else value > self.hi):
            self._fail(given, name, where, "is outside the allowed range")
        return value


@dataclasses.dataclass(frozen=True)
class Str(Spec):
    """A non-empty string, optionally one of ``choices``."""

    choices: tuple[str, ...] | None = None

    def describe(self) -> str:
        return f"one of {list(self.choices)}" if self.choices else "a non-empty string"

    def check(self, value, name, where):
        if not isinstance(value, str):
            self._fail(value, name, where, "is not a string")
        if not value.strip():
            self._fail(value, name, where, "is empty")
        if self.choices is not None and value not in self.choices:
            self._fail(value, name, where, "is not a known choice")
        return value


@dataclasses.dataclass(frozen=True)
class Bool(Spec):
    """true or false (TOML booleans only: 1 and "yes" are refused)."""

    def describe(self) -> str:
        return "true or false"

    def check(self, value, name, where):
        if not isinstance(value, bool):
            self._fail(value, name, where, "is not a boolean")
        return value


@dataclasses.dataclass(frozen=True)
class ListOf(Spec):
    """A list of ``min_len``..``max_len`` items, each checked by ``item``."""

    item: Spec
    min_len: int = 1
    max_len: int | None = None
    unique: bool = False

    def describe(self) -> str:
        size = f"{self.min_len}" + (f"-{self.max_len}" if self.max_len is not None else "+")
        return f"a list of {size} items, each {self.item.describe()}" + (", no repeats" if self.unique else "")

    def check(self, value, name, where):
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list):
            self._fail(value, name, where, "is not a list")
        if len(value) < self.min_len:
            self._fail(value, name, where, "is empty" if not value else "has too few items")
        if self.max_len is not None and len(value) > self.max_len:
            self._fail(value, name, where, "has too many items")
        out = [self.item.check(v, f"{name}[{i}]", where) for i, v in enumerate(value)]
        if self.unique and len({_key(v) for v in out}) != len(out):
            self._fail(value, name, where, "repeats an item")
        return out


def _key(v):
    return repr(v)


@dataclasses.dataclass(frozen=True)
class TableOf(Spec):
    """A TOML table (dict) of ``min_len``+ entries: values checked by ``item``; keys, if
    ``keys`` is given, from that set."""

    item: Spec
    keys: tuple[str, ...] | None = None
    min_len: int = 1

    def describe(self) -> str:
        keys = f" with keys from {list(self.keys)}" if self.keys else ""
        return f"a table of {self.min_len}+ entries{keys}, each {self.item.describe()}"

    def check(self, value, name, where):
        if not isinstance(value, Mapping):
            self._fail(value, name, where, "is not a table")
        if len(value) < self.min_len:
            self._fail(value, name, where, "is empty")
        out = {}
        for k, v in value.items():
            if self.keys is not None and k not in self.keys:
                self._fail(value, name, where, f"has an unknown key {k!r}")
            out[k] = self.item.check(v, f"{name}.{k}", where)
        return out


@dataclasses.dataclass(frozen=True)
class Any_(Spec):
    """Anything (used only where a runner validates the structure itself)."""

    def describe(self) -> str:
        return "any value"

    def check(self, value, name, where):
        return value


def infer(default) -> Spec:
    """The spec implied by a default value: its type, finite, lists and tables non-empty."""
    if isinstance(default, bool):
        return Bool()
    if isinstance(default, int):
        return Num(integer=True)
    if isinstance(default, float):
        return Num()
    if isinstance(default, str):
        return Str()
    if isinstance(default, (list, tuple)):
        return ListOf(infer(default[0]) if default else Any_(), min_len=1 if default else 0)
    if isinstance(default, Mapping):
        first = next(iter(default.values()), None)
        return TableOf(infer(first) if default else Any_(), min_len=1 if default else 0)
    return Any_()


class UnknownParameter(ParameterError, AttributeError):
    """A parameter name that a parameter set does not have (an AttributeError too, so
    ``getattr(p, name, default)`` and ``hasattr`` work)."""


class FrozenTable(dict):
    """A table value of :class:`Parameters`: a dict (JSON-serialisable as one) that refuses changes."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("a parameter table is frozen; copy it with dict(...) to change it")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = __ior__ = _refuse

    def __reduce__(self):
        return (type(self), (dict(self),))


def _frozen(value):
    """Lists become tuples and tables :class:`FrozenTable`, recursively."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, Mapping):
        return FrozenTable({k: _frozen(v) for k, v in value.items()})
    return value


def _thawed(value):
    if isinstance(value, tuple):
        return [_thawed(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _thawed(v) for k, v in value.items()}
    return value


class Parameters:
    """The checked parameters of one run, as a runner receives them: attribute access
    (``p.supply_psig``), frozen (lists as tuples, tables as :class:`FrozenTable`), and an
    unknown name refused with the name and the set's own names.

    Built by :meth:`Schema.parameters` from values the schema has checked, so each field's type
    and range are the schema's and its default the definition's; nothing restates them.
    """

    __slots__ = ("_owner", "_values")

    def __init__(self, owner: str, values: Mapping[str, Any]):
        object.__setattr__(self, "_owner", owner)
        object.__setattr__(self, "_values", {k: _frozen(v) for k, v in values.items()})

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        values = object.__getattribute__(self, "_values")
        if name not in values:
            raise UnknownParameter(f"{object.__getattribute__(self, '_owner')}: no parameter {name!r}; "
                                   f"parameters: {sorted(values)}")
        return values[name]

    def __setattr__(self, name, value):
        raise AttributeError(f"{self._owner}: parameters are frozen (cannot set {name!r})")

    def __delattr__(self, name):
        raise AttributeError(f"{self._owner}: parameters are frozen (cannot delete {name!r})")

    def __dir__(self):
        return sorted(self._values)

    def __eq__(self, other):
        return isinstance(other, Parameters) and (self._owner, self._values) == (other._owner, other._values)

    def __hash__(self):
        return hash((self._owner, tuple(self._values)))

    def __repr__(self):
        inner = ", ".join(f"{k}={v!r}" for k, v in self._values.items())
        return f"Parameters({self._owner}: {inner})"

    def __reduce__(self):
        return (type(self), (self._owner, self.as_dict()))

    @property
    def owner(self) -> str:
        """Whose parameters these are (an experiment id)."""
        return self._owner

    def names(self) -> tuple[str, ...]:
        return tuple(self._values)

    def as_dict(self) -> dict[str, Any]:
        """A plain, mutable copy (lists and dicts again), e.g. for a summary."""
        return {k: _thawed(v) for k, v in self._values.items()}


Rule = Callable[[Mapping[str, Any]], None]


@dataclasses.dataclass(frozen=True)
class Schema:
    """The fields of one parameter set and the rules that relate them.

    Attributes:
      fields: name -> spec; a name missing here is checked against its default's type.
      rules: functions of the whole (normalised) dict; each raises ParameterError naming fields.
    """

    fields: Mapping[str, Spec] = dataclasses.field(default_factory=dict)
    rules: tuple[Rule, ...] = ()

    def validate(self, params: Mapping[str, Any], defaults: Mapping[str, Any],
                 where: Callable[[str], str] | str = "", overridden=()) -> dict[str, Any]:
        """Checks every field of ``params``, then every rule; returns the normalised dict.

        Args:
          params: the values to check.
          defaults: the definition's own values (for fields without a spec).
          where: a prefix naming the origin, or a function key -> prefix (an override named
            by its option, the others by their file).
        """
        origin = where if callable(where) else (lambda key: where)
        out = {}
        for key, value in params.items():
            spec = self.fields.get(key)
            if spec is None:
                spec = infer(defaults.get(key, value))
            out[key] = spec.check(value, key, origin(key))
        for rule in self.rules:
            try:
                rule(out)
            except ParameterError as exc:
                fields = getattr(rule, "fields", ())
                named = [f for f in fields if f in overridden] or list(fields)
                prefix = origin(named[0]) if named else origin("")
                msg = str(exc)
                raise ParameterError(f"{prefix}: {msg}" if prefix and not msg.startswith(prefix) else msg) from None
        return out

    def parameters(self, owner: str, values: Mapping[str, Any], names) -> Parameters:
        """The typed parameter set of checked ``values`` (what :meth:`validate` returned): exactly
        the fields ``names`` (a definition's own), none missing, none extra."""
        missing = sorted(set(names) - set(values))
        extra = sorted(set(values) - set(names))
        if missing or extra:
            bad, why = (missing[0], "is missing") if missing else (extra[0], "is not a parameter")
            raise UnknownParameter(f"{owner}: {bad!r} {why}; parameters: {sorted(names)}")
        return Parameters(owner, values)


def rule(*fields: str):
    """Decorator naming the fields a rule relates (the first one's origin prefixes the message)."""
    def wrap(fn):
        fn.fields = fields
        return fn
    return wrap


def less_than(lo_key: str, hi_key: str) -> Rule:
    """Rule: params[lo_key] < params[hi_key]."""
    @rule(lo_key, hi_key)
    def check(p):
        if lo_key in p and hi_key in p and not p[lo_key] < p[hi_key]:
            raise ParameterError(f"{lo_key}={p[lo_key]!r} must be less than {hi_key}={p[hi_key]!r}")
    return check


def parse_value(text: str, option: str = "--set"):
    """One value in TOML value syntax; text that is not TOML is kept as a bare string.

    An empty value is refused here (it would otherwise become the empty string).
    """
    if not text.strip():
        raise ParameterError(f"{option}: empty value; give a TOML value (a number, true/false, "
                             f"\"text\", [a, b] or {{k = v}})")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except ValueError as exc:
        if not isinstance(exc, tomllib.TOMLDecodeError):   # an integer past Python's 4300-digit limit
            digits = sum(c.isdigit() for c in text)
            raise ParameterError(f"{option}: a number of {digits} digits is not a usable value; "
                                 "give a finite number (at most 4300 digits)") from None
        if any(c in text for c in "[]{}\"'=\n"):
            raise ParameterError(f"{option}: {text!r} is not a TOML value") from None
        return text.strip()


def check_value(name: str, value, spec: Spec, where: str = ""):
    """Checks one value against a spec (for environment arguments and data-file fields)."""
    return spec.check(value, name, where)


def check_all(values: Mapping[str, Any], specs: Mapping[str, Spec], where: str = "") -> dict[str, Any]:
    """Checks several named values; returns them normalised."""
    return {k: specs[k].check(v, k, where) if k in specs else v for k, v in values.items()}


def is_sequence(value) -> bool:
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes))
