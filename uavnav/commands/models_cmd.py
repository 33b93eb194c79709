"""``uavnav models``: list the shipped trained models"""

import argparse
import json

NAME = "models"
SUMMARY = "list the shipped trained models"
DESCRIPTION = """\
List the trained models shipped with uavnav: name, world, number of agents, algorithm, the link
latency it was trained to tolerate (DELAY: actions applied up to that many policy steps late; '-'
for none) and the training config that made each (reproduce one with 'uavnav train --config
CONFIG'), then the scripted heading baselines of the fleet world (fleet-nN-scripted, for any N; not
trained).
Use a name with 'uavnav eval --model NAME' or in a mission file.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a JSON list instead of a table")


def run(args: argparse.Namespace) -> int:
    from uavnav.policy import list_models, list_scripted_baselines

    models = list_models() + list_scripted_baselines()
    if args.json:
        rows = [
            {
                "name": m.name,
                "world": m.world,
                "num_agents": m.num_agents,
                "algorithm": m.algorithm,
                "max_action_delay_steps": m.max_action_delay_steps,
                "config": m.config,
            }
            for m in models
        ]
        print(json.dumps(rows))
        return 0
    width = max(len(m.name) for m in models)
    print(f"{'NAME':<{width}}  {'WORLD':<8}  {'N':>2}  {'ALGORITHM':<11}  {'DELAY':>5}  CONFIG")
    for m in models:
        delay = str(m.max_action_delay_steps) if m.max_action_delay_steps else "-"
        print(
            f"{m.name:<{width}}  {m.world:<8}  {m.num_agents:>2}  {m.algorithm:<11}  {delay:>5}  {m.config}"
        )
    return 0
