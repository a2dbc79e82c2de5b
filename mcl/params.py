"""Documented parameters: every settings dataclass field carries its doc and unit.

A settings field is declared with ``param(default, doc, unit=..., source=...)``; the text is
the one source of the docs that ``mcl config show`` prints and that the shipped
``default_config.toml`` carries as comments.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["ParamDoc", "param", "param_doc", "param_docs"]


@dataclass(frozen=True)
class ParamDoc:
    """The documentation of one settings field: what it is, its unit and the textbook name."""

    doc: str
    unit: str = ""
    source: str = ""

    def text(self) -> str:
        """Return one line: the doc, then (unit; source) where given."""
        extra = "; ".join(s for s in (self.unit, self.source) if s)
        return f"{self.doc} ({extra})" if extra else self.doc


def param(
    default: Any = dataclasses.MISSING,
    doc: str = "",
    *,
    unit: str = "",
    source: str = "",
    factory: Callable[[], Any] | None = None,
) -> Any:
    """Return a dataclass field with a default (or ``factory``) and its ``ParamDoc``."""
    if not doc:
        raise ValueError("a settings field needs a doc")
    meta = {"param": ParamDoc(doc, unit, source)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def param_doc(cls: type, name: str) -> ParamDoc | None:
    """Return the ``ParamDoc`` of field ``name`` of dataclass ``cls`` (None if undocumented)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            doc = f.metadata.get("param")
            return doc if isinstance(doc, ParamDoc) else None
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def param_docs(cls: type) -> dict[str, ParamDoc]:
    """Return field name -> ``ParamDoc`` for the documented fields of dataclass ``cls``."""
    out: dict[str, ParamDoc] = {}
    for f in dataclasses.fields(cls):
        doc = f.metadata.get("param")
        if isinstance(doc, ParamDoc):
            out[f.name] = doc
    return out
