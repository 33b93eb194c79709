"""Bad airframe names and config files give one-line errors naming the key, value and expectation."""

from pathlib import Path

import pytest

from fdm import FdmConfigError, Fleet, FleetConfig, load_fleet_config
from fdm.config import default_fleet_config


def _one_line(error: pytest.ExceptionInfo[FdmConfigError]) -> str:
    message = str(error.value)
    assert "\n" not in message
    return message


def test_unknown_airframe_lists_the_known_ones() -> None:
    with pytest.raises(FdmConfigError) as error:
        Fleet(1, FleetConfig(airframe="cessna"))
    message = _one_line(error)
    assert "'cessna'" in message and "f450" in message and "mavic" in message


def test_rates_must_divide_each_other() -> None:
    with pytest.raises(FdmConfigError) as error:
        FleetConfig(physics_hz=400.0, telemetry_hz=60.0)
    assert "telemetry_hz" in _one_line(error)
    with pytest.raises(FdmConfigError, match="physics_hz"):
        FleetConfig(physics_hz=100.0, telemetry_hz=50.0)


@pytest.mark.parametrize(
    "text, key",
    [
        ("physics_hz: fast\n", "physics_hz"),
        ("airfram: mavic\n", "airfram"),
        ("wind: {turbulence: hurricane}\n", "wind.turbulence"),
        ("sensors: {gps_hz: 7}\n", "sensors.gps_hz"),
        ("[1, 2]\n", "mapping"),
    ],
)
def test_bad_config_file_names_file_and_key(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "fleet.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FdmConfigError) as error:
        load_fleet_config(path)
    message = _one_line(error)
    assert str(path) in message and key in message


def test_missing_file_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(FdmConfigError) as error:
        load_fleet_config(tmp_path / "nope.yaml")
    assert "cannot read" in _one_line(error)


def test_shipped_defaults_match_the_dataclass() -> None:
    assert default_fleet_config() == FleetConfig()
