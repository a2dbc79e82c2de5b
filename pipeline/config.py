"""Filter configuration files: TOML <-> ``FilterConfig``.

A config file has one table per level of FilterConfig: ``[filter]`` for its own fields and one
table per nested settings dataclass (``[motion]``, ``[beam]``, ``[likelihood_field]``,
``[estimator]``, ...). A file may set any subset of the keys; the others keep their defaults.
Unknown tables or keys, values of the wrong type, non-finite numbers (inf, nan) and values
outside a setting's documented range raise InputError naming the file and key, before any work.
TOML has no null: a setting that can be off (None) is written ``false``.

The shipped ``pipeline/default_config.toml`` is generated from the dataclass defaults by
``render_defaults()`` (``mcl config write-defaults`` rewrites it); a test checks that the
shipped file equals the rendered text, so it cannot drift while the defaults are tuned. Each
key's comment is its field's ``mcl.params.ParamDoc`` (doc, unit, source).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import textwrap
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.params import param_doc

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 needs the tomli backport
    import tomli as tomllib

__all__ = [
    "DEFAULT_CONFIG_PATH",
    "PRESETS",
    "RENAMED_KEYS",
    "TOP_SECTION",
    "choices",
    "config_to_dict",
    "field_doc",
    "load_config",
    "parse_config",
    "render_config",
    "render_defaults",
    "sections",
    "write_defaults",
]

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent / "default_config.toml"
TOP_SECTION = "filter"
# Shipped configurations that ``--config NAME`` selects when no file NAME exists.
PRESETS: dict[str, Path] = {
    "kidnap": Path(__file__).resolve().parent / "preset_kidnap.toml",
}
OFF = False
"""The TOML spelling of None (a setting turned off)."""

_COMMENT_WIDTH = 96

# Keys that older config files may still name: key -> (its replacement, how it changed).
RENAMED_KEYS: dict[str, tuple[str, str]] = {
    "beam_step": (
        "n_beams_used",
        "a beam count spread over the field of view (every (n // n_beams_used)-th beam) "
        "instead of every beam_step-th beam",
    ),
}


def choices() -> dict[tuple[str, str], tuple[str, ...]]:
    """Return (section, key) -> the allowed values of a string setting, from the registries."""
    from mcl.config import SENSOR_MODELS
    from mcl.raycast.registry import CASTER_NAMES
    from mcl.resampling.resamplers import RESAMPLERS

    return {
        (TOP_SECTION, "sensor_model"): tuple(SENSOR_MODELS),
        (TOP_SECTION, "ray_caster"): tuple(CASTER_NAMES),
        (TOP_SECTION, "resampler"): tuple(RESAMPLERS),
    }


# ---------------------------------------------------------------------------------------------
# Introspection
# ---------------------------------------------------------------------------------------------


def _hints(cls: type) -> dict[str, Any]:
    """Return the resolved type hints of a dataclass."""
    module = sys.modules[cls.__module__]
    return typing.get_type_hints(cls, globalns=vars(module))


def _is_settings(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def sections() -> dict[str, type]:
    """Return section name -> dataclass: ``filter`` for FilterConfig, one per nested field."""
    out: dict[str, type] = {TOP_SECTION: FilterConfig}
    for name, hint in _hints(FilterConfig).items():
        if _is_settings(hint):
            out[name] = hint
    return out


def _scalar_fields(cls: type) -> list[tuple[str, Any]]:
    """Return (name, type hint) of a dataclass's init fields that are not nested dataclasses."""
    hints = _hints(cls)
    return [
        (f.name, hints[f.name])
        for f in dataclasses.fields(cls)
        if f.init and not _is_settings(hints[f.name])
    ]


def _is_optional(hint: Any) -> tuple[bool, Any]:
    """Return (whether ``hint`` is ``X | None``, X)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return True, args[0]
    return False, hint


def field_doc(section: str, name: str) -> str:
    """Return the comment text of one field: its ParamDoc, the choices, how to turn it off.

    "" for a field without a ParamDoc.
    """
    cls = sections()[section]
    doc = param_doc(cls, name)
    if doc is None:
        return ""
    text = doc.text()
    allowed = choices().get((section, name))
    if allowed and not all(f'"{c}"' in text for c in allowed):
        text += " One of: " + ", ".join(f'"{c}"' for c in allowed) + "."
    if _is_optional(_hints(cls)[name])[0] and "false" not in text:
        text += " false: off."
    return text


def _section_doc(section: str) -> str:
    """Return the comment under a section header: the FilterConfig field's ParamDoc."""
    if section == TOP_SECTION:
        return ""
    doc = param_doc(FilterConfig, section)
    return doc.text() if doc is not None else ""


# ---------------------------------------------------------------------------------------------
# Rendering
# ---------------------------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    """Return ``value`` as a TOML literal (None is written as false, which means off)."""
    if value is None:
        return "false"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {type(value).__name__} values to TOML")


def config_to_dict(config: FilterConfig) -> dict[str, dict[str, Any]]:
    """Return ``{section: {key: value}}`` of a config (None stays None)."""
    out: dict[str, dict[str, Any]] = {}
    for section, cls in sections().items():
        obj = config if section == TOP_SECTION else getattr(config, section)
        out[section] = {name: getattr(obj, name) for name, _ in _scalar_fields(cls)}
    return out


_HEADER = """\
# Filter configuration for `mcl run --config FILE.toml`: every parameter of
# mcl.config.FilterConfig, in SI units (metres, radians, seconds).
#
# A file may set any subset of these keys; the others keep their defaults. Unknown tables or
# keys and values of the wrong type are errors. A setting that can be off (None) is off when
# set to false.
"""

_GENERATED = """\
#
# This file is generated from the dataclass defaults: regenerate it with
#   mcl config write-defaults
# (or `python -m pipeline config write-defaults`) instead of editing it by hand.
"""


def _comment(text: str) -> list[str]:
    """Return ``text`` wrapped into ``# `` comment lines."""
    return ["# " + line for line in textwrap.wrap(text, _COMMENT_WIDTH)] or ["#"]


def render_config(config: FilterConfig, *, title: str | None = None) -> str:
    """Return ``config`` as a documented TOML text that ``parse_config`` reads back equal."""
    lines = _HEADER.splitlines()
    if title is None:
        lines += _GENERATED.splitlines()
    else:
        lines += ["#", *_comment(title)]
    values = config_to_dict(config)
    for section, cls in sections().items():
        lines += ["", f"[{section}]"]
        summary = _section_doc(section)
        if summary:
            lines += _comment(summary)
        for name, _hint in _scalar_fields(cls):
            value = values[section][name]
            text = field_doc(section, name)
            if name.endswith("_rad") and isinstance(value, float) and math.isfinite(value):
                text += f" This value: {math.degrees(value):.6g} deg."
            if text:
                lines += _comment(text.strip())
            lines.append(f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def render_defaults() -> str:
    """Return the text of the shipped defaults file, generated from ``FilterConfig()``."""
    return render_config(FilterConfig())


def write_defaults(path: Path | None = None) -> Path:
    """Write ``render_defaults()`` to ``path`` (default: the shipped file); return the path."""
    target = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    target.write_text(render_defaults(), encoding="utf-8")
    return target


# ---------------------------------------------------------------------------------------------
# Parsing
# ---------------------------------------------------------------------------------------------


def _type_name(hint: Any) -> str:
    optional, base = _is_optional(hint)
    name = getattr(base, "__name__", str(base))
    return f"{name} or false (off)" if optional else name


def _convert(source: object, section: str, key: str, hint: Any, value: Any) -> Any:
    """Return ``value`` checked against ``hint``; raise InputError naming file and key."""
    optional, base = _is_optional(hint)
    where = f"[{section}] {key}"
    if optional and value is OFF and base is not bool:
        return None
    ok = False
    out = value
    if base is bool:
        ok = isinstance(value, bool)
    elif base is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif base is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        out = float(value) if ok else value
    elif base is str:
        ok = isinstance(value, str)
    if not ok:
        raise InputError(
            source, f"{where}: expected {_type_name(hint)}, got {type(value).__name__} {value!r}"
        )
    if base is float and not math.isfinite(out):
        raise InputError(source, f"{where}: must be a finite number, got {out!r}")
    allowed = choices().get((section, key))
    if allowed is not None and out not in allowed:
        raise InputError(source, f"{where}: {out!r} is not one of {', '.join(allowed)}")
    return out


def parse_config(
    data: Mapping[str, Any], source: object = "<config>", base: FilterConfig | None = None
) -> FilterConfig:
    """Return ``base`` (default: ``FilterConfig()``) updated with the tables of ``data``."""
    base = base if base is not None else FilterConfig()
    known = sections()
    top_changes: dict[str, Any] = {}
    for section, table in data.items():
        cls = known.get(section)
        if cls is None:
            names = ", ".join(f"[{s}]" for s in known)
            raise InputError(source, f"unknown table [{section}] (known: {names})")
        if not isinstance(table, Mapping):
            raise InputError(source, f"{section}: expected a table [{section}], got a value")
        fields = dict(_scalar_fields(cls))
        changes: dict[str, Any] = {}
        for key, value in table.items():
            hint = fields.get(key)
            renamed = RENAMED_KEYS.get(key)
            if hint is None and renamed is not None and renamed[0] in fields:
                raise InputError(
                    source, f"[{section}] {key} was replaced by {renamed[0]}: {renamed[1]}"
                )
            if hint is None:
                raise InputError(
                    source, f"[{section}] unknown key {key!r} (known: {', '.join(fields)})"
                )
            changes[key] = _convert(source, section, key, hint, value)
        if section == TOP_SECTION:
            top_changes.update(changes)
        elif changes:
            try:
                top_changes[section] = dataclasses.replace(getattr(base, section), **changes)
            except (ValueError, TypeError) as exc:
                raise InputError(source, f"[{section}] {exc}") from None
    try:
        return dataclasses.replace(base, **top_changes)
    except (ValueError, TypeError) as exc:
        raise InputError(source, f"[{TOP_SECTION}] {exc}") from None


def load_config(path: str | Path | None, base: FilterConfig | None = None) -> FilterConfig:
    """Return the FilterConfig of a TOML file or preset name (None: the defaults).

    Raise InputError if the file is missing or bad. A ``path`` that names no file but a key of
    ``PRESETS`` (``kidnap``) loads that shipped file.
    """
    if path is None:
        return base if base is not None else FilterConfig()
    path = Path(path)
    if not path.exists() and str(path) in PRESETS:
        path = PRESETS[str(path)]
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        names = ", ".join(sorted(PRESETS))
        raise InputError(path, f"no such config file (shipped presets: {names})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"cannot read config: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, f"not valid TOML: {exc}") from None
    return parse_config(data, path, base)
