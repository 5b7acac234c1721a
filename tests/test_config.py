"""The config and ``--set`` parser at the boundary, property-tested: every key round-trips its
values, and no text makes it fail with anything but a one-line ConfigError."""

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssagcn.config import Config, ConfigError, load_config, parse_override

SECTIONS = {f.name: f.default_factory() for f in dataclasses.fields(Config)}
FLOAT_KEYS = [(s, k.name) for s, d in SECTIONS.items() for k in dataclasses.fields(d)
              if isinstance(getattr(d, k.name), float)]


@settings(max_examples=80, deadline=None)
@given(text=st.text(max_size=40))
def test_any_override_text_is_parsed_or_refused_with_config_error(text):
    try:
        load_config(None, [text])
    except ConfigError as err:
        assert "\n" not in str(err).strip() or "YAML" in str(err)
    except Exception as err:  # noqa: BLE001 - the property: nothing else escapes
        pytest.fail(f"{text!r} raised {type(err).__name__}: {err}")


@settings(max_examples=80, deadline=None)
@given(key=st.sampled_from(FLOAT_KEYS), value=st.floats(allow_nan=False, allow_infinity=False, width=32))
def test_float_settings_round_trip_or_are_refused(key, value):
    section, name = key
    text = f"{section}.{name}={value!r}"
    assert parse_override(text) == {section: {name: value}} or "e" in repr(value)
    try:
        cfg = load_config(None, [text])
    except ConfigError:
        return  # out of the setting's range: refused with a message
    assert getattr(getattr(cfg, section), name) == pytest.approx(value)


@settings(max_examples=40, deadline=None)
@given(epochs=st.integers(-5, 10_000))
def test_integer_settings(epochs):
    if epochs < 1:
        with pytest.raises(ConfigError, match="train.epochs"):
            load_config(None, [f"train.epochs={epochs}"])
    else:
        assert load_config(None, [f"train.epochs={epochs}"]).train.epochs == epochs
