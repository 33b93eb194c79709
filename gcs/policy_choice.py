"""Which policy flies a mission, refused before anything flies if it does not fit.

``policy: auto`` (the default) picks the shipped fleet model for the mission's agent count,
preferring Safe-MADDPG and, of those, one trained for link latency (its world applied actions
late), since the GCS flies it over real links. When none is shipped the mission is refused with a
one-line error that names the scripted fallback; the GCS never silently flies a baseline in place
of a trained model.
Any other value goes to :func:`uavnav.policy.load_model` (a shipped name, a checkpoint path, or the
scripted heading controller ``fleet-n{N}-scripted``). The model's observation/action spec must match
the mission (world, agent count, layout, cruise altitude), via :func:`uavnav.contract.check_spec`.

A trained model acts at the rate it was trained at (its config's ``env.control_hz``), or at the
mission's ``policy_hz`` when it sets one: the control loop runs at the mission's ``control_hz``,
which must be a whole multiple of it, and between two policy steps the actions are held, as the
training world held them. Its safety layer keeps the separation it was trained to keep
(``collision_distance_m + safety_margin_m`` of its world), and never less than the mission's
``min_separation_m``.
"""

import dataclasses
from pathlib import Path
from typing import Any

from gcs.mission import AUTO_POLICY, MissionConfig
from uavnav.contract import FleetContractParams, check_spec, fleet_spec, observes_previous_action
from uavnav.errors import UserError


@dataclasses.dataclass(frozen=True)
class ChosenPolicy:
    name: str
    algorithm: str
    model: Any  # uavnav.policy.LoadedModel
    params: FleetContractParams
    ticks_per_action: int = 1  # control ticks between two policy steps
    trained_safety_distance_m: float = 0.0  # the safety layer's trained separation (0: none)
    previous_action: bool = False  # the policy observes the action it last gave


def scripted_name(num_agents: int) -> str:
    return f"fleet-n{num_agents}-scripted"


def _shipped_fleet_model(num_agents: int) -> str | None:
    from uavnav.policy import list_models

    candidates = [m for m in list_models() if m.world == "fleet" and m.num_agents == num_agents]
    candidates.sort(key=lambda m: (m.algorithm != "safe-maddpg", m.max_action_delay_steps == 0, m.name))
    return candidates[0].name if candidates else None


def choose_policy(mission: MissionConfig, source: str) -> ChosenPolicy:
    """Load the mission's policy and check it fits; raises UserError (exit 2) otherwise."""
    from uavnav.policy import load_model

    n = mission.num_vehicles
    name = mission.policy
    if name == AUTO_POLICY:
        shipped = _shipped_fleet_model(n)
        if shipped is None:
            raise UserError(
                f"{source}: key 'policy': no shipped fleet model for {n} agents; "
                f"set 'policy: {scripted_name(n)}' (scripted heading controller) or a checkpoint path"
            )
        name = shipped
    beside_mission = Path(source).parent / name
    if name.endswith(".pt") and not Path(name).is_absolute() and beside_mission.is_file():
        name = str(beside_mission)  # a checkpoint path in a mission file is relative to that file
    model = load_model(name)
    if model.spec.world != "fleet":
        raise UserError(
            f"{source}: key 'policy': {name} was trained for the {model.spec.world} world, not fleet"
        )
    known = {f.name for f in dataclasses.fields(FleetContractParams)}
    trained = {k: v for k, v in model.spec.params.items() if k in known}
    params = FleetContractParams(**{**trained, "cruise_alt_m": mission.cruise_alt_m})
    previous_action = observes_previous_action(model.spec)
    check_spec(model.spec, fleet_spec(n, params, previous_action), f"{source}: policy {name}")
    trained_env = model.config.get("env", {}) if model.algorithm != "scripted" else {}
    return ChosenPolicy(
        name=name,
        algorithm=model.algorithm,
        model=model,
        params=params,
        ticks_per_action=_ticks_per_action(
            mission.control_hz, mission.policy_hz or trained_env.get("control_hz"), name, source
        ),
        trained_safety_distance_m=float(
            trained_env.get("collision_distance_m", 0.0) + trained_env.get("safety_margin_m", 0.0)
        ),
        previous_action=previous_action,
    )


def _ticks_per_action(control_hz: float, policy_hz: float | None, name: str, source: str) -> int:
    if policy_hz is None:
        return 1
    ratio = control_hz / float(policy_hz)
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise UserError(
            f"{source}: key 'control_hz': {control_hz:g} Hz is not a whole multiple of the "
            f"{float(policy_hz):g} Hz policy rate of {name} (its training rate unless 'policy_hz' sets one)"
        )
    return round(ratio)
