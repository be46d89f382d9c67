"""Config validation: clear errors that name the field and the fix."""

import subprocess
import sys
import tomllib

import pytest

from granslip import config, config_text
from granslip.engine.timestep import stable_timestep


def test_presets_load_and_print_round_trip():
    for name in config.PRESETS:
        cfg = config.preset(name)
        again = config.from_dict(tomllib.loads(config.dump(cfg)))
        assert again == cfg
    out = subprocess.run([sys.executable, "-m", "granslip.cli", "config", "--preset",
                          "paper-hooke"], capture_output=True, text=True, check=True).stdout
    cfg = config.from_dict(tomllib.loads(out))
    assert cfg.system.n == 4000 and cfg.contact.model == "hooke"
    # the paper's 10 measured legs, as 2 packings x (1 conditioning + 5 measured cycles)
    assert (cfg.protocol.cycles - cfg.protocol.discard_cycles) * len(cfg.seeds) == 10
    assert "# " in out  # commented


@pytest.mark.parametrize("data, field, hint", [
    ({"contact": {"kn": -1.0}}, "contact.kn", "greater than 0"),
    ({"contact": {"xmu": -0.1}}, "contact.xmu", "greater than or equal to 0"),
    ({"contact": {"modle": "hertz"}}, "contact.modle", "unknown key"),
    ({"system": {"n": "many"}}, "system.n", "valid integer"),
    ({"integration": {"dt": 0.5}}, "integration.dt", "use dt <="),
    ({"protocol": {"cycles": 2, "discard_cycles": 2}}, "discard_cycles", "nothing is measured"),
    ({"protocol": {"p_max": None}}, "p_max", "strain_max"),
])
def test_bad_values_name_field_and_fix(data, field, hint):
    with pytest.raises(config.ConfigError) as err:
        config.from_dict(data, "test.toml")
    msg = str(err.value)
    assert field in msg and hint in msg


def test_timestep_bound_scales_with_stiffness():
    soft = config.from_dict({"contact": {"kn": 1e3}})
    stiff = config.from_dict({"contact": {"kn": 1e5}})
    assert soft.dt > stiff.dt
    b_soft = stable_timestep(soft.contact.law(), 0.05)
    b_stiff = stable_timestep(stiff.contact.law(), 0.05)
    assert b_soft / b_stiff == pytest.approx(10.0)  # dt ~ kn^-1/2
    assert soft.dt < b_soft


def test_invalid_toml_is_reported(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[contact\nkn = 1")
    with pytest.raises(config.ConfigError, match="not valid TOML"):
        config.load(p)


@pytest.mark.parametrize("name", config.PRESETS)
def test_presets_show_every_key(name):
    """`granslip config --preset` is the reference of the keys: each one is set, or shown
    commented out, with a comment that says what it does."""
    text = config_text.preset_text(name)
    full = config.preset(name).model_dump()
    for section, values in full.items():
        if not isinstance(values, dict):
            continue
        for key in values:
            assert f"\n{key} =" in text or f"\n# {key} =" in text, f"{section}.{key}"
