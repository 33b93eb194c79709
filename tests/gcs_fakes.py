"""Stand-ins for the parts of a gcs.vehicle.Vehicle that one control tick reads."""

import types

import numpy as np

from gcs.estimator import VehicleEstimate
from gcs.guard import GUARD_CAUSES
from gcs.vehicle import Phase


def flying_vehicle(index: int, pos: list[float], vel: list[float], rtt_s: float) -> types.SimpleNamespace:
    """Just what a control tick reads of a vehicle in the FLYING phase (no conventions: no sends)."""
    estimate = VehicleEstimate(True, np.array(pos), np.array(vel), np.zeros(3), np.zeros(3), np.zeros(3))
    estimator = types.SimpleNamespace(estimate=lambda: estimate, truth=lambda: None, scoring=False)
    link = types.SimpleNamespace(rtt_s=rtt_s, silence_s=lambda: 0.0)
    return types.SimpleNamespace(
        index=index,
        name=f"v{index}",
        phase=Phase.FLYING,
        estimator=estimator,
        link=link,
        last_estimate=None,
        conventions=None,
        reached=False,
        fence_violated=False,
        failure=None,
        guard_hold_ned=None,
        guard_started_s=None,
        guard_holds=dict.fromkeys(GUARD_CAUSES, 0),
    )
