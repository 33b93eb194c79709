"""Build one JSBSim ``FGFDMExec`` for an airframe, with the uavnav autopilot system loaded.

Our own models live in ``fdm/data/aircraft``; the autopilot is ``fdm/data/systems``. A bundled
model (``jsbsim:F450``) is flown through a small wrapper written at run time into a private
temporary directory: it keeps the bundled metrics, mass, gear, propulsion and aerodynamics files
and replaces the bundled flight control with the uavnav autopilot, so every airframe takes the
same setpoints.
"""

import functools
import os
import tempfile
from importlib import resources
from pathlib import Path

import jsbsim

from fdm.airframes import BUNDLED_PREFIX, Airframe
from fdm.errors import FdmConfigError

FT = 0.3048

_BUNDLED_PARTS = (
    ("metrics", "Metrics.xml"),
    ("mass_balance", "Mass.xml"),
    ("ground_reactions", "Gear.xml"),
    ("propulsion", "Propulsion.xml"),
)


def data_dir() -> Path:
    return Path(str(resources.files("fdm.data")))


@functools.cache
def _bundled_wrapper_dir(model: str) -> Path:
    """A directory holding ``<model>/<model>.xml`` that reuses a bundled model's parts."""
    source = Path(jsbsim.get_default_root_dir()) / "aircraft" / model
    if not (source / f"{model}.xml").is_file():
        raise FdmConfigError(f"airframe model {BUNDLED_PREFIX}{model}: not bundled with jsbsim")
    root = Path(tempfile.mkdtemp(prefix="uavnav-fdm-"))
    (root / model).mkdir()
    parts = "\n".join(f'  <{tag} file="{(source / name).as_posix()}"/>' for tag, name in _BUNDLED_PARTS)
    aero = (source / "Aero.xml").as_posix()
    (root / model / f"{model}.xml").write_text(
        f'<?xml version="1.0"?>\n<fdm_config name="{model}" version="2.0" release="BETA">\n{parts}\n'
        f'  <system file="uavnav_autopilot"/>\n  <aerodynamics file="{aero}"/>\n</fdm_config>\n',
        encoding="utf-8",
    )
    return root


def new_fdm(airframe: Airframe, physics_dt_s: float) -> jsbsim.FGFDMExec:
    """A loaded, not yet initialised JSBSim instance of ``airframe`` stepping at ``physics_dt_s``."""
    os.environ.setdefault("JSBSIM_DEBUG", "0")
    data = data_dir()
    fdm = jsbsim.FGFDMExec(str(data), None)
    fdm.set_debug_level(0)
    if airframe.bundled:
        model = airframe.model.removeprefix(BUNDLED_PREFIX)
        fdm.set_aircraft_path(str(_bundled_wrapper_dir(model)))
        fdm.set_engine_path(str(Path(jsbsim.get_default_root_dir()) / "engine"))
    else:
        model = airframe.model
        fdm.set_aircraft_path(str(data / "aircraft"))
        fdm.set_engine_path(str(data / "engine"))
    fdm.set_systems_path(str(data / "systems"))
    if not fdm.load_model(model):
        raise FdmConfigError(f"airframe {airframe.name!r}: JSBSim could not load model {airframe.model!r}")
    fdm.set_dt(physics_dt_s)
    for name, value in airframe.mixer_properties().items():
        fdm[name] = value
    return fdm
