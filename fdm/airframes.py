"""Airframes: which JSBSim model to load and the figures the autopilot's mixer needs.

The table lives in ``fdm/data/airframes.yaml``. The mixer coefficients and the normalisation
from angular acceleration to differential motor thrust are derived here from the motor geometry,
the inertia and the measured static thrust, so the autopilot's gains are in physical units
(rad/s^2 per rad/s) and the same gains fly both airframes.
"""

import dataclasses
from importlib import resources
from typing import Any

import numpy as np
import yaml

from fdm.errors import FdmConfigError

BUNDLED_PREFIX = "jsbsim:"


@dataclasses.dataclass(frozen=True)
class Motor:
    x_fwd_m: float
    y_right_m: float
    spin: int


@dataclasses.dataclass(frozen=True)
class Airframe:
    name: str
    model: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    max_thrust_n: float
    torque_per_thrust_m: float
    hover_thrust_norm: float
    idle_thrust_norm: float
    rest_height_m: float
    motors: tuple[Motor, ...]

    @property
    def bundled(self) -> bool:
        """True for a model shipped with the jsbsim package rather than in ``fdm/data``."""
        return self.model.startswith(BUNDLED_PREFIX)

    def mixer_properties(self) -> dict[str, float]:
        """JSBSim properties of the autopilot's mixer and normalisation for this airframe.

        Roll torque of motor i is ``-y_i T_i``, pitch torque ``x_i T_i`` and yaw torque
        ``spin_i k_q T_i`` (k_q the reaction torque per thrust), with T_i in units of the
        maximum thrust; each coefficient is scaled so the largest is 1.
        """
        x = np.array([m.x_fwd_m for m in self.motors])
        y = np.array([m.y_right_m for m in self.motors])
        spin = np.array([float(m.spin) for m in self.motors])
        roll = -y / np.max(np.abs(y))
        pitch = x / np.max(np.abs(x))
        yaw = spin
        ixx, iyy, izz = self.inertia_kg_m2
        t_max = self.max_thrust_n
        props = {
            "ap/airframe/hover-thrust-norm": self.hover_thrust_norm,
            "ap/airframe/idle-thrust-norm": self.idle_thrust_norm,
            "ap/airframe/thrust-per-accel": self.mass_kg / (len(self.motors) * t_max),
            "ap/airframe/roll-unit-per-accel": ixx / (t_max * float(np.sum(-y * roll))),
            "ap/airframe/pitch-unit-per-accel": iyy / (t_max * float(np.sum(x * pitch))),
            "ap/airframe/yaw-unit-per-accel": izz / (t_max * self.torque_per_thrust_m * len(self.motors)),
        }
        for i in range(len(self.motors)):
            props[f"ap/mix/m{i}-roll"] = float(roll[i])
            props[f"ap/mix/m{i}-pitch"] = float(pitch[i])
            props[f"ap/mix/m{i}-yaw"] = float(yaw[i])
        return props


def _table() -> dict[str, Any]:
    text = resources.files("fdm.data").joinpath("airframes.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text)


def airframe_names() -> list[str]:
    return sorted(_table())


def load_airframe(name: str) -> Airframe:
    """The airframe called ``name``; an unknown name raises :class:`FdmConfigError` listing the known ones."""
    table = _table()
    if name not in table:
        raise FdmConfigError(f"unknown airframe {name!r}, expected one of {', '.join(sorted(table))}")
    entry = dict(table[name])
    motors = tuple(Motor(**motor) for motor in entry.pop("motors"))
    if len(motors) != 4:
        raise FdmConfigError(f"airframe {name!r}: the mixer flies quadcopters, got {len(motors)} motors")
    inertia = tuple(float(v) for v in entry.pop("inertia_kg_m2"))
    return Airframe(name=name, motors=motors, inertia_kg_m2=inertia, **entry)  # type: ignore[arg-type]
