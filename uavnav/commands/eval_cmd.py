"""``uavnav eval``: evaluate a trained model or checkpoint over test episodes"""

import argparse
import dataclasses
import json
from pathlib import Path

NAME = "eval"
SUMMARY = "evaluate a trained model or checkpoint over test episodes"
DESCRIPTION = """\
Run test episodes of a trained policy without exploration noise (with its safety layer, if it has
one) in the world it was trained for, and report success rate, collisions per 1000 episodes, mean
episode reward, minimum separation, safety interventions and time to target. Episodes reset with
seeds S, S+1, ...; training never uses seeds below 2**30.

examples:
  uavnav eval --model particle-n3-safe-maddpg --episodes 1000 --seed 7
  uavnav eval --model fleet-n3-scripted --config fleet-n3-safe-maddpg --safety-from fleet-n3-safe-maddpg
  uavnav eval --checkpoint runs/particle-n3-maddpg-20260101-120000/model.pt --episodes 200 --json
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--model", metavar="NAME", help="a shipped model (see 'uavnav models')")
    source.add_argument(
        "--checkpoint", metavar="PATH", type=Path, help="a checkpoint file (e.g. RUN_DIR/model.pt)"
    )
    parser.add_argument("--episodes", type=int, default=1000, help="test episodes (default: 1000)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the first test episode (default: 7)")
    parser.add_argument("--worlds", type=int, default=100, help="parallel particle worlds (default: 100)")
    parser.add_argument(
        "--config",
        metavar="FILE|NAME",
        help="evaluate in the world of this training config instead of the one the model was trained in "
        "(refused if the model was made for another world or number of agents)",
    )
    parser.add_argument(
        "--safety-from",
        metavar="NAME|PATH",
        help="correct the actions with this model's safety layer instead of the model's own (e.g. the "
        "scripted fleet controller with a trained layer); it must be made for the same world and N",
    )
    parser.add_argument(
        "--action-delay-steps",
        type=int,
        metavar="K",
        help="fleet world: apply every action K policy steps late, as a link's latency would "
        "(default: the world's own setting, normally 0)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def run(args: argparse.Namespace) -> int:
    import torch

    from uavnav.commands.train_cmd import make_world
    from uavnav.contract import check_spec
    from uavnav.errors import UserError
    from uavnav.evaluation import evaluate
    from uavnav.policy import load_model, scripted_model_for
    from uavnav.training_config import WorldKind, load_train_config, world_config_from_mapping

    torch.set_num_threads(1)
    if args.episodes < 1:
        raise UserError(f"--episodes: got {args.episodes}, expected an integer >= 1")
    if args.seed < 0:
        raise UserError(f"--seed: got {args.seed}, expected an integer >= 0")
    if args.worlds < 1:
        raise UserError(f"--worlds: got {args.worlds}, expected an integer >= 1")
    if args.model is not None and (args.model.endswith(".pt") or "/" in args.model):
        raise UserError(f"--model {args.model}: expected a shipped model name; use --checkpoint for a file")
    source = args.model if args.model is not None else str(args.checkpoint)
    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise UserError(f"{args.checkpoint}: no such checkpoint")
    model = load_model(source)
    if args.config is not None:
        config, _ = load_train_config(args.config)
        world, env_config = config.world, config.env
    else:
        stored = model.config
        world = WorldKind(stored.get("world", WorldKind.PARTICLE.value))
        env_config = world_config_from_mapping(
            world, stored.get("env", {}), source=f"{source} (stored config)"
        )
    if args.action_delay_steps is not None:
        if world is not WorldKind.FLEET:
            raise UserError("--action-delay-steps: only the fleet world models link latency")
        if args.action_delay_steps < 0:
            raise UserError(f"--action-delay-steps: got {args.action_delay_steps}, expected an integer >= 0")
        env_config = dataclasses.replace(
            env_config, action_delay_steps=args.action_delay_steps, action_delay_jitter_steps=0
        )
    worlds = min(args.worlds, args.episodes) if world is WorldKind.PARTICLE else 1
    env = make_world(world, env_config, worlds)
    if model.algorithm == "scripted" and env.spec.world == "fleet":
        model = scripted_model_for(env.spec)  # the controller adapts to the world's pitch limit and scales
    check_spec(model.spec, env.spec, source, expected_by="the world")
    if args.safety_from is not None:
        donor = load_model(args.safety_from)
        if donor.safety is None:
            raise UserError(f"--safety-from {args.safety_from}: that model has no safety layer")
        check_spec(donor.spec, env.spec, f"--safety-from {args.safety_from}", expected_by="the world")
        model = model._replace(name=f"{model.name}+safety:{donor.name}", safety=donor.safety)
    report = evaluate(model, env, args.episodes, args.seed)
    delay = {} if args.action_delay_steps is None else {"action_delay_steps": args.action_delay_steps}
    if args.json:
        print(json.dumps({**report.to_json(), **delay}))
        return 0
    time_to_target = (
        "n/a" if report.mean_time_to_target_s is None else f"{report.mean_time_to_target_s:.2f} s"
    )
    print(f"model {report.model} ({report.algorithm}), {report.episodes} episodes from seed {report.seed}")
    print(f"  success rate               {report.success_rate:.1%}")
    print(
        f"  collisions per 1000 eps    {report.collisions_per_1000_episodes:.1f} ({report.collisions} in all)"
    )
    print(f"  mean episode reward        {report.mean_episode_reward:.2f}")
    separation = f"{report.min_separation:.3f} (episode mean {report.mean_min_separation:.3f})"
    print(f"  min separation             {separation}")
    print(f"  interventions per episode  {report.interventions_per_episode:.2f}")
    print(f"  infeasible per episode     {report.infeasible_per_episode:.2f}")
    print(f"  mean time to target        {time_to_target}")
    print(f"  reached, per agent         {' '.join(f'{r:.1%}' for r in report.agent_reach_rates)}")
    if delay:
        print(f"  actions applied late by    {args.action_delay_steps} policy steps")
    return 0
