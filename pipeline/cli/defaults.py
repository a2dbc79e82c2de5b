"""Option defaults read from the settings dataclasses, imported only when they are needed.

A typer option's default is a ``FieldDefault``: click calls it for the value when a command
runs, and ``--help`` prints ``str()`` of it. Either imports the dataclass's module then, so
importing ``pipeline.cli`` imports no Numba module, and no default is written twice. A
``--x/--no-x`` flag shows its default with ``show_default=FlagDefault(...)``.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from typing import Any

__all__ = ["FieldDefault", "FlagDefault", "field_value"]


def _field_default(cls: type, name: str) -> Any:
    """Return the default of dataclass field ``name`` (calling its factory)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            if f.default is not dataclasses.MISSING:
                return f.default
            if f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
            raise ValueError(f"{cls.__name__}.{name} has no default")
    raise AttributeError(f"{cls.__name__} has no field {name!r}")


def field_value(spec: str) -> Any:
    """Return the default of ``"module:Class.field[.field...]"`` (a dataclass's field, then
    the fields of its default value) or of a function's keyword, ``"module:function(kw)"``."""
    module_name, _, path = spec.partition(":")
    module = importlib.import_module(module_name)
    if path.endswith(")"):
        name, _, keyword = path[:-1].partition("(")
        return inspect.signature(getattr(module, name)).parameters[keyword].default
    cls_name, first, *rest = path.split(".")
    obj: Any = _field_default(getattr(module, cls_name), first)
    for name in rest:
        obj = getattr(obj, name)
    return obj


def _text(value: Any) -> str:
    if value is None:
        return "off"
    return f"{value:g}" if isinstance(value, float) else str(value)


class FieldDefault:
    """A lazy option default: the value of a dataclass field (``field_value(spec)``).

    ``use=False`` makes the option's value None (the setting then comes from elsewhere, e.g. a
    config file) while the help still shows the dataclass default, after ``note``.
    """

    def __init__(self, spec: str, *, use: bool = True, note: str = "") -> None:
        self.spec = spec
        self.use = use
        self.note = note
        self._value: Any = None
        self._known = False

    def value(self) -> Any:
        """Return the field's default (imported once)."""
        if not self._known:
            self._value = field_value(self.spec)
            self._known = True
        return self._value

    def __call__(self) -> Any:
        return self.value() if self.use else None

    def __str__(self) -> str:
        return f"{self.note}{_text(self.value())}"

    def __repr__(self) -> str:
        return f"FieldDefault({self.spec!r})"


class FlagDefault(str):
    """The help text of a ``--x/--no-x`` flag's default: ``x`` or ``no-x`` after the field."""

    def __new__(cls, spec: str, name: str) -> FlagDefault:
        obj = super().__new__(cls, name)
        obj.spec = spec
        obj.flag = name
        return obj

    spec: str
    flag: str

    def __str__(self) -> str:
        return self.flag if field_value(self.spec) else f"no-{self.flag}"

    def __format__(self, format_spec: str) -> str:
        return format(str(self), format_spec)
