"""Typed YAML configs: every kind of bad file gives one line naming file, key, value, expectation."""

import dataclasses
from pathlib import Path
from typing import Literal

import pytest

from uavnav.config import InvalidValue, dump_yaml, from_mapping, load_config, setting
from uavnav.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Inner:
    lr: float = setting(0.01, gt=0.0)
    hidden: tuple[int, ...] = (64, 64)


@dataclasses.dataclass(frozen=True)
class Outer:
    name: str
    agents: int = setting(3, ge=1, le=16)
    world: Literal["particle", "fleet"] = "particle"
    inner: Inner = dataclasses.field(default_factory=Inner)
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.world == "fleet" and self.agents > 10:
            raise InvalidValue("agents", self.agents, "at most 10 in the fleet world")


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "run.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_loads_nested_values_with_defaults(tmp_path: Path) -> None:
    config = load_config(write(tmp_path, "name: a\nagents: 5\ninner:\n  lr: 1\n"), Outer)
    assert config == Outer(name="a", agents=5, inner=Inner(lr=1.0))
    assert isinstance(config.inner.lr, float)


def test_round_trips_through_yaml(tmp_path: Path) -> None:
    config = Outer(name="b", world="fleet", seed=4)
    assert load_config(write(tmp_path, dump_yaml(config)), Outer) == config


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("name: a\nagnets: 3\n", "key 'agnets': got 3, expected no such key; known keys: name, agents"),
        ("name: a\nagents: three\n", "key 'agents': got 'three', expected an integer"),
        ("name: a\nagents: 0\n", "key 'agents': got 0, expected a number >= 1"),
        ("name: a\ninner:\n  lr: -1\n", "key 'inner.lr': got -1, expected a number > 0"),
        ("name: a\ninner:\n  hidden: [64, x]\n", "key 'inner.hidden[1]': got 'x', expected an integer"),
        ("name: a\nworld: moon\n", "key 'world': got 'moon', expected one of 'particle', 'fleet'"),
        ("agents: 3\n", "key 'name': missing, expected a string"),
        ("name: a\nworld: fleet\nagents: 12\n", "key 'agents': got 12, expected at most 10"),
        ("- 1\n- 2\n", "key '<top level>': got [1, 2], expected a mapping of Outer settings"),
        ("name: [unclosed\n", "not valid YAML at line"),
    ],
)
def test_bad_values_name_file_key_value_and_expectation(tmp_path: Path, text: str, fragment: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        load_config(path, Outer)
    message = str(caught.value)
    assert message.startswith(str(path))
    assert fragment in message
    assert "\n" not in message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "absent.yaml", Outer)


def test_booleans_are_not_numbers() -> None:
    with pytest.raises(ConfigError, match="expected an integer"):
        from_mapping(Outer, {"name": "a", "agents": True})
