"""Filter configuration files: TOML <-> ``mcl.filter.FilterConfig``.

A config file has one table per level of FilterConfig: ``[filter]`` for its own fields and one
table per nested settings dataclass (``[motion]``, ``[beam]``, ``[likelihood_field]``,
``[estimator]``). A file may set any subset of the keys; the others keep their defaults.
Unknown tables or keys, and values of the wrong type, raise InputError naming the file and key.

The shipped ``pipeline/default_config.toml`` is generated from the dataclass defaults by
``render_defaults()`` (``mcl config write-defaults`` rewrites it); a test checks that the
shipped file equals the rendered text, so it cannot drift while the defaults are tuned.
Comments come from ``FIELD_DOCS`` or, for a field missing there, from the ``- ``name``: text``
entries of its dataclass docstring.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import textwrap
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from converters.errors import InputError
from mcl.filter import FilterConfig

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 needs the tomli backport
    import tomli as tomllib

__all__ = [
    "DEFAULT_CONFIG_PATH",
    "FIELD_DOCS",
    "PRESETS",
    "TOP_SECTION",
    "config_to_dict",
    "field_doc",
    "load_config",
    "parse_config",
    "render_config",
    "render_defaults",
    "write_defaults",
]

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent / "default_config.toml"
TOP_SECTION = "filter"
# Shipped configurations that ``--config NAME`` selects when no file NAME exists.
PRESETS: dict[str, Path] = {
    "kidnap": Path(__file__).resolve().parent / "preset_kidnap.toml",
}

# Comment text per (section, key), with units. Fields missing here fall back to the dataclass
# docstrings; a test requires every field to have one or the other.
FIELD_DOCS: dict[tuple[str, str], str] = {
    ("filter", "n_particles"): (
        "Number of particles (count) at initialization, and throughout when [kld] is disabled; "
        "`mcl run --particles` overrides it."
    ),
    ("filter", "sensor_model"): (
        'Sensor model: "beam" (Thrun et al. 2005, Table 6.1) or "likelihood_field" (Table 6.3).'
    ),
    ("filter", "ray_caster"): (
        'Ray caster for the beam model: {ray_casters}. "table" looks ranges up in a '
        "precomputed, disk-cached range table (fastest)."
    ),
    ("filter", "occupied_threshold"): (
        "P(occupied) at or above which a map cell stops a ray and counts as an obstacle "
        "(probability, 0..1; unknown cells always do)."
    ),
    ("filter", "init_max_occupancy"): (
        "Global initialization samples cells with P(occupied) below this (probability, 0..1); "
        "a particle whose centre lies in any other cell scores the sensor model's floor."
    ),
    ("filter", "resampler"): "Resampling scheme: {resamplers}.",
    ("filter", "resample_on_motion"): (
        "Resample only on steps where the robot moved (bool; AMCL-style)."
    ),
    ("filter", "resample_ess_fraction"): (
        "Resample when the effective sample size falls below this fraction of the particle "
        "count (fraction, 0..1); false turns the ESS test off."
    ),
    ("filter", "resample_every_n"): "Resample at most every n-th filter update (count, >= 1).",
    ("filter", "agreement_tolerance_m"): (
        "Scan agreement counts a beam end point within this distance of an obstacle as "
        "explained (m)."
    ),
    ("motion", "alpha1"): (
        "Rotation noise from rotation, odometry motion model (rad^2 per rad^2; Thrun Table 5.6)."
    ),
    ("motion", "alpha2"): "Rotation noise from translation (rad^2 per m^2).",
    ("motion", "alpha3"): "Translation noise from translation (m^2 per m^2).",
    ("motion", "alpha4"): "Translation noise from rotation (m^2 per rad^2).",
    ("motion", "update_min_d_m"): (
        "Motion gate: skip the filter update until the robot has translated this far (m; "
        "AMCL update_min_d)."
    ),
    ("motion", "update_min_a_rad"): (
        "Motion gate: ...or rotated this much (rad; AMCL update_min_a)."
    ),
    (
        "beam",
        "z_hit",
    ): "Weight of the hit Gaussian in the beam mixture (normalized with the others).",
    ("beam", "z_short"): "Weight of the short-reading exponential (unexpected obstacles).",
    ("beam", "z_max"): "Weight of the max-range point mass (no return).",
    ("beam", "z_rand"): "Weight of the uniform random-reading component (> 0).",
    ("beam", "sigma_hit_m"): "Standard deviation of the hit Gaussian (m).",
    ("beam", "lambda_short_per_m"): "Rate of the short-reading exponential (1/m).",
    ("beam", "beam_step"): "Use every beam_step-th beam of a scan (count; 1 = all beams).",
    ("beam", "tempering"): (
        "Exponent on the product of beam likelihoods (1 = plain Bayes; smaller flattens the "
        "posterior so one ambiguous scan cannot collapse the cloud)."
    ),
    (
        "beam",
        "table_resolution_m",
    ): "Bin width of the tabulated log p(z | z*) of the fast path (m).",
    ("likelihood_field", "z_hit"): "Weight of the Gaussian on the end point's obstacle distance.",
    ("likelihood_field", "z_rand"): "Weight of the uniform random-reading component (> 0).",
    ("likelihood_field", "sigma_hit_m"): (
        "Standard deviation of the Gaussian on the end point's distance to the nearest "
        "obstacle (m)."
    ),
    ("likelihood_field", "max_distance_m"): (
        "End point distances beyond this are clamped (m; AMCL laser_likelihood_max_dist)."
    ),
    (
        "likelihood_field",
        "beam_step",
    ): "Use every beam_step-th beam (count; max-range readings are skipped).",
    (
        "likelihood_field",
        "tempering",
    ): "Exponent on the product of beam likelihoods (1 = plain Bayes).",
    ("estimator", "cell_m"): (
        "Cluster grid cell size in position (m; AMCL uses 0.5). The estimate is the mean of the "
        "heaviest cluster."
    ),
    ("estimator", "cell_rad"): "Cluster grid cell size in heading (rad).",
    ("estimator", "converged_weight"): (
        "Converged needs the heaviest cluster to hold at least this share of the weight (0..1)..."
    ),
    ("kld", "enabled"): (
        "KLD-sampling (Fox 2003): adapt the particle count at each resampling to the cloud's "
        "spread (bool); false keeps n_particles fixed."
    ),
    (
        "kld",
        "min_particles",
    ): "Lower bound on the adapted particle count (count; AMCL min_particles).",
    (
        "kld",
        "max_particles",
    ): "Upper bound on the adapted particle count (count; AMCL max_particles).",
    ("kld", "epsilon"): (
        "Bound on the KL divergence between the sample and the true posterior (nats; AMCL kld_err)."
    ),
    ("kld", "confidence"): (
        "Probability 1 - delta that the bound holds (0.5..1); the standard normal quantile of it "
        "is used (AMCL passes its kld_z raw instead)."
    ),
    ("kld", "bin_m"): "Histogram bin size in x and y for counting occupied bins (m).",
    ("kld", "bin_rad"): "Histogram bin size in heading (rad).",
    ("estimator", "converged_spread_m"): (
        "...and its position spread (sqrt of the largest eigenvalue of its xy covariance) to be "
        "below this (m)."
    ),
}

_COMMENT_WIDTH = 96


def _choices() -> dict[str, tuple[str, ...]]:
    """Return the allowed values of the string fields, from the registries."""
    from mcl.raycast import CASTER_NAMES
    from mcl.resample import RESAMPLERS

    return {
        "sensor_model": ("beam", "likelihood_field"),
        "ray_caster": tuple(CASTER_NAMES),
        "resampler": tuple(RESAMPLERS),
    }


# ---------------------------------------------------------------------------------------------
# Introspection
# ---------------------------------------------------------------------------------------------


def _hints(cls: type) -> dict[str, Any]:
    """Return the resolved type hints of a dataclass."""
    module = sys.modules[cls.__module__]
    return typing.get_type_hints(cls, globalns=vars(module))


def _sections() -> dict[str, type]:
    """Return section name -> dataclass: ``filter`` for FilterConfig, one per nested field."""
    out: dict[str, type] = {TOP_SECTION: FilterConfig}
    for name, hint in _hints(FilterConfig).items():
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out[name] = hint
    return out


def _scalar_fields(cls: type) -> list[tuple[str, Any]]:
    """Return (name, type hint) of a dataclass's init fields that are not nested dataclasses."""
    hints = _hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if not f.init or (isinstance(hint, type) and dataclasses.is_dataclass(hint)):
            continue
        out.append((f.name, hint))
    return out


def _is_optional(hint: Any) -> tuple[bool, Any]:
    """Return (whether ``hint`` is ``X | None``, X)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return True, args[0]
    return False, hint


# "- ``a``: text", "- ``a``, ``b`` (note): text", "- ``a`` / ``b``: text"
_DOC_ENTRY = re.compile(r"^- ((?:``\w+``(?:\s*\([^)]*\))?\s*(?:,|/|and)?\s*)+):\s*(.*)$")


def _docstring_entries(cls: type) -> dict[str, str]:
    """Return field -> text from ``- ``a``, ``b``: text`` lines of a dataclass docstring."""
    doc = textwrap.dedent("\n".join((cls.__doc__ or "").splitlines()[1:]))
    out: dict[str, str] = {}
    current: list[str] = []
    text: list[str] = []

    def flush() -> None:
        joined = " ".join(text).strip()
        for name in current:
            out[name] = joined[:1].upper() + joined[1:]

    for raw in doc.splitlines():
        line = raw.strip()
        m = _DOC_ENTRY.match(line)
        if m:
            flush()
            current = re.findall(r"``(\w+)``", m.group(1))
            text = [m.group(2)]
        elif current and line and not line.startswith("- ") and raw.startswith(" "):
            text.append(line)
        else:
            flush()
            current, text = [], []
    flush()
    return out


def field_doc(section: str, name: str) -> str:
    """Return the comment text of one field ("" if neither FIELD_DOCS nor a docstring has it)."""
    text = FIELD_DOCS.get((section, name))
    if text is None:
        cls = _sections()[section]
        text = _docstring_entries(cls).get(name, "")
    choices = _choices()
    for placeholder, key in (("{ray_casters}", "ray_caster"), ("{resamplers}", "resampler")):
        text = text.replace(placeholder, ", ".join(f'"{c}"' for c in choices[key]))
    return text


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
    for section, cls in _sections().items():
        obj = config if section == TOP_SECTION else getattr(config, section)
        out[section] = {name: getattr(obj, name) for name, _ in _scalar_fields(cls)}
    return out


_HEADER = """\
# Filter configuration for `mcl run --config FILE.toml`: every parameter of
# mcl.filter.FilterConfig, in SI units (metres, radians, seconds).
#
# A file may set any subset of these keys; the others keep their defaults. Unknown tables or
# keys and values of the wrong type are errors.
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
    for section, cls in _sections().items():
        lines += ["", f"[{section}]"]
        summary = (cls.__doc__ or "").strip().splitlines()
        if section != TOP_SECTION and summary:
            lines += _comment(summary[0].rstrip(".") + ".")
        for name, _hint in _scalar_fields(cls):
            value = values[section][name]
            text = field_doc(section, name)
            if name.endswith("_rad") and isinstance(value, float) and math.isfinite(value):
                text += f" This value: {math.degrees(value):.6g} deg."
            lines += _comment(text)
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
    if optional and value is False:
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
    choices = _choices().get(key) if section == TOP_SECTION else None
    if choices is not None and out not in choices:
        raise InputError(source, f"{where}: {out!r} is not one of {', '.join(choices)}")
    return out


def parse_config(
    data: Mapping[str, Any], source: object = "<config>", base: FilterConfig | None = None
) -> FilterConfig:
    """Return ``base`` (default: ``FilterConfig()``) updated with the tables of ``data``."""
    base = base if base is not None else FilterConfig()
    sections = _sections()
    top_changes: dict[str, Any] = {}
    for section, table in data.items():
        cls = sections.get(section)
        if cls is None:
            known = ", ".join(f"[{s}]" for s in sections)
            raise InputError(source, f"unknown table [{section}] (known: {known})")
        if not isinstance(table, Mapping):
            raise InputError(source, f"{section}: expected a table [{section}], got a value")
        fields = dict(_scalar_fields(cls))
        changes: dict[str, Any] = {}
        for key, value in table.items():
            hint = fields.get(key)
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
