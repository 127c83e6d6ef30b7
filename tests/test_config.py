from dataclasses import dataclass, field

import pytest

from fardp.config import ConfigError, from_dict, load_config, to_dict


@dataclass
class Inner:
    width: int = 64
    lr: float = 1e-3
    name: str = "a"


@dataclass
class Outer:
    inner: Inner = field(default_factory=Inner)
    flag: bool = False
    sizes: tuple[int, ...] = (1, 2)


def test_defaults_yaml_and_overrides(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("inner:\n  width: 128\nflag: true\n")
    cfg = load_config(Outer, p, ["inner.lr=3e-4", "sizes=[4, 5, 6]"])
    assert cfg.inner.width == 128 and cfg.inner.lr == pytest.approx(3e-4) and cfg.flag is True
    assert cfg.sizes == (4, 5, 6)
    assert from_dict(Outer, to_dict(cfg)) == cfg  # round trip through the stored form


def test_unknown_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match="inner.widht"):
        load_config(Outer, None, ["inner.widht=3"])


def test_wrong_type_is_named():
    with pytest.raises(ConfigError, match="inner.width"):
        load_config(Outer, None, ["inner.width=abc"])
    with pytest.raises(ConfigError, match="flag"):
        load_config(Outer, None, ["flag=3"])


def test_bad_override_syntax():
    with pytest.raises(ConfigError, match="key=value"):
        load_config(Outer, None, ["inner.width"])
