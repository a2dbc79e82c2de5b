"""Filter configuration TOML: the shipped defaults, round trips and precise errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.params import param_doc, param_docs
from pipeline import config as pc


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "user.toml"
    path.write_text(text)
    return path


def test_shipped_defaults_file_is_the_rendered_defaults() -> None:
    shipped = pc.DEFAULT_CONFIG_PATH.read_text(encoding="utf-8")
    assert shipped == pc.render_defaults(), (
        "pipeline/default_config.toml is stale: regenerate it with `mcl config write-defaults`"
    )


def test_defaults_round_trip() -> None:
    data = pc.tomllib.loads(pc.render_defaults())
    assert pc.parse_config(data) == FilterConfig()
    assert pc.load_config(pc.DEFAULT_CONFIG_PATH) == FilterConfig()
    nested = {
        f.name
        for f in dataclasses.fields(FilterConfig)
        if dataclasses.is_dataclass(f.default_factory)
    }  # every nested settings dataclass is a table of its own
    assert {"motion", "beam", "likelihood_field", "estimator"} <= nested
    assert set(data) == {"filter"} | nested


def test_every_parameter_is_in_the_file_with_a_comment() -> None:
    text = pc.render_defaults()
    lines = text.splitlines()
    values = pc.config_to_dict(FilterConfig())
    for fields in values.values():
        for name in fields:
            idx = next(
                i for i, line in enumerate(lines) if line.startswith(f"{name} = ")
            )  # the first occurrence is enough to check that comments precede keys
            assert lines[idx - 1].startswith("# ")
    top = {f.name for f in dataclasses.fields(FilterConfig)}
    assert set(values["filter"]) | (set(values) - {"filter"}) == top


def test_every_field_of_every_section_has_a_param_doc() -> None:
    missing = [
        f"[{section}] {name}"
        for section, cls in pc.sections().items()
        for name, _ in pc._scalar_fields(cls)
        if param_doc(cls, name) is None
    ]
    missing += [
        f"[{section}] (the section)"
        for section in pc.sections()
        if section != pc.TOP_SECTION and param_doc(FilterConfig, section) is None
    ]
    assert missing == [], "fields without mcl.params.param(...): " + ", ".join(missing)


def test_units_are_stated() -> None:
    for section, cls in pc.sections().items():
        for name, doc in param_docs(cls).items():
            if name.endswith("_m"):
                assert "m" in doc.unit, (section, name, doc)
            if name.endswith("_rad"):
                assert "rad" in doc.unit, (section, name, doc)


def test_comments_are_the_param_docs() -> None:
    text = pc.render_defaults()
    for section, cls in pc.sections().items():
        block = text.split(f"\n[{section}]\n", 1)[1].split("\n[", 1)[0]
        for name, doc in param_docs(cls).items():
            if name not in dict(pc._scalar_fields(cls)):
                continue
            comment = pc.field_doc(section, name)
            assert comment.startswith(doc.text()), (section, name)
            words = " ".join(
                line[2:] for line in block.split(f"\n{name} = ", 1)[0].splitlines()[-8:]
            )
            assert doc.doc.split()[-1] in words, (section, name)


def test_string_choices_come_from_the_registries() -> None:
    from mcl.config import SENSOR_MODELS
    from mcl.raycast.registry import CASTER_NAMES
    from mcl.resampling.resamplers import RESAMPLERS

    got = pc.choices()
    assert got[("filter", "ray_caster")] == tuple(CASTER_NAMES)
    assert got[("filter", "resampler")] == tuple(RESAMPLERS)
    assert got[("filter", "sensor_model")] == tuple(SENSOR_MODELS)


def test_partial_file_keeps_other_defaults(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        '[filter]\nn_particles = 123\nresampler = "stratified"\n[beam]\nsigma_hit_m = 1\n',
    )
    cfg = pc.load_config(path)
    assert cfg.n_particles == 123 and cfg.resampler == "stratified"
    assert cfg.beam.sigma_hit_m == 1.0 and isinstance(cfg.beam.sigma_hit_m, float)
    assert cfg.beam.z_hit == FilterConfig().beam.z_hit
    assert cfg.motion == FilterConfig().motion


@pytest.mark.parametrize("key", ["resample_ess_fraction", "adaptive_tempering_ess_ratio"])
def test_false_turns_an_optional_setting_off(tmp_path: Path, key: str) -> None:
    cfg = pc.load_config(write(tmp_path, f"[filter]\n{key} = false\n"))
    assert getattr(cfg, key) is None
    text = pc.render_config(cfg)
    assert f"{key} = false" in text
    assert pc.parse_config(pc.tomllib.loads(text)) == cfg
    assert "false" in pc.field_doc("filter", key)  # the comment says how to turn it off
    with pytest.raises(InputError, match=f"{key}: expected float or false"):
        pc.load_config(write(tmp_path, f"[filter]\n{key} = true\n"))


def test_non_default_config_round_trips() -> None:
    base = FilterConfig()
    cfg = dataclasses.replace(
        base,
        n_particles=77,
        sensor_model="likelihood_field",
        motion=dataclasses.replace(base.motion, alpha2=0.123456789012345),
        estimator=dataclasses.replace(base.estimator, cell_rad=0.1),
    )
    assert pc.parse_config(pc.tomllib.loads(pc.render_config(cfg, title="x"))) == cfg


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[filter]\nn_particle = 5\n", "[filter] unknown key 'n_particle'"),
        ("[beams]\nz_hit = 1.0\n", "unknown table [beams]"),
        ("[filter]\nn_particles = 1.5\n", "[filter] n_particles: expected int"),
        ("[filter]\nn_particles = true\n", "[filter] n_particles: expected int"),
        ('[motion]\nalpha1 = "big"\n', "[motion] alpha1: expected float"),
        ("[filter]\nresample_on_motion = 1\n", "[filter] resample_on_motion: expected bool"),
        ('[filter]\nsensor_model = "laser"\n', "[filter] sensor_model: 'laser' is not one of"),
        ('[filter]\nresampler = "best"\n', "[filter] resampler: 'best' is not one of"),
        ("[beam]\nz_rand = 0.0\n", "[beam] z_rand must be > 0"),
        ("[filter]\nn_particles = 0\n", "[filter] n_particles must be >= 1"),
        ("filter = 3\n", "expected a table [filter]"),
        ("[beam]\nbeam_step = 2\n", "[beam] beam_step was replaced by n_beams_used"),
        ("[likelihood_field]\nbeam_step = 1\n", "beam_step was replaced by n_beams_used"),
        ("[smoothing]\nbeam_step = 2\n", "[smoothing] beam_step was replaced by n_beams_used"),
        ("[filter]\nbeam_step = 2\n", "[filter] unknown key 'beam_step'"),
        ("[beam]\nn_beams_used = -1\n", "[beam] n_beams_used >= 0"),
        ("[filter\n", "not valid TOML"),
    ],
)
def test_errors_name_file_and_key(tmp_path: Path, text: str, needle: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        pc.load_config(path)
    message = str(err.value)
    assert message.startswith(str(path)), message
    assert needle in message, message
    assert "\n" not in message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such config file"):
        pc.load_config(tmp_path / "nope.toml")


def test_write_defaults(tmp_path: Path) -> None:
    out = pc.write_defaults(tmp_path / "d.toml")
    assert out.read_text() == pc.render_defaults()


def test_kidnap_preset_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # no file called "kidnap" here
    cfg = pc.load_config("kidnap")
    assert cfg.smoothing.move_jumps_across
    # everything else keeps the defaults (augmented MCL's challenger is on in both)
    base = FilterConfig()
    assert base.augmented.enabled and base.augmented.mode == "challenger"
    assert dataclasses.replace(cfg, smoothing=base.smoothing) == base
    assert dataclasses.replace(cfg.smoothing, move_jumps_across=False) == base.smoothing
    assert pc.PRESETS["kidnap"].is_file()


def test_a_file_named_like_a_preset_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kidnap").write_text("[filter]\nn_particles = 1234\n", encoding="utf-8")
    cfg = pc.load_config("kidnap")
    assert cfg.n_particles == 1234 and not cfg.smoothing.move_jumps_across


def test_unknown_name_lists_the_presets(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="shipped presets: kidnap"):
        pc.load_config(tmp_path / "nope.toml")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[beam]\ntempering = inf\n", "[beam] tempering: must be a finite number"),
        ("[motion]\nalpha1 = nan\n", "[motion] alpha1: must be a finite number"),
        ("[filter]\noccupied_threshold = 2.0\n", "occupied_threshold must be a probability"),
        ("[filter]\ninit_max_occupancy = 0.0\n", "init_max_occupancy must be a probability"),
        ("[filter]\nresample_every_n = 0\n", "resample_every_n must be >= 1"),
        ("[filter]\nresample_ess_fraction = -1.0\n", "resample_ess_fraction must be"),
        ("[filter]\nagreement_tolerance_m = 0.0\n", "agreement_tolerance_m must be > 0"),
        ("[beam]\ntable_resolution_m = 1e-9\n", "table_resolution_m >= 0.001"),
    ],
)
def test_values_outside_their_range_are_errors(tmp_path: Path, text: str, needle: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=r"c\.toml") as info:
        pc.load_config(path)
    assert needle in str(info.value)
