"""``uavnav train``: train MADDPG, PER-MADDPG or Safe-MADDPG from a config"""

import argparse
import datetime
from pathlib import Path
from typing import Any

NAME = "train"
SUMMARY = "train MADDPG, PER-MADDPG or Safe-MADDPG from a config"
DESCRIPTION = """\
Train MADDPG, PER-MADDPG or Safe-MADDPG (thesis Algorithm 1) from a training config.

A run directory (OUT/CONFIG-NAME-YYYYmmdd-HHMMSS) receives config.yaml (the config with every
default filled in), metrics.csv (one row per logging interval: reward per agent, collisions,
success, safety interventions, critic and actor loss, current and target Q), model.pt (the policy,
usable by 'uavnav eval --checkpoint') and resume.pt. Checkpoints are written atomically; after a
kill, '--resume RUN_DIR' continues from the last one and produces the same results as an
uninterrupted run.

examples:
  uavnav train --config particle-n3-safe-maddpg          a shipped config by name
  uavnav train --config configs/train/particle-n5-maddpg.yaml --out runs
  uavnav train --resume runs/particle-n5-maddpg-20260101-120000
  uavnav train --config fleet-n3-safe-maddpg --mavlink tcp:127.0.0.1:5760,tcp:127.0.0.1:5770,...
      the same fleet config through a running 'uavnav sitl --vehicles 3 --lockstep'
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--config",
        metavar="FILE|NAME",
        help="a training config file, or the name of a shipped one (see configs/train/)",
    )
    source.add_argument("--resume", metavar="RUN_DIR", type=Path, help="continue a killed or stopped run")
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("runs"),
        help="where new run directories go (default: runs)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (e.g. in logs)")
    parser.add_argument(
        "--mavlink",
        metavar="URL,...",
        help="fleet world only: train through a running 'uavnav sitl --lockstep' fleet (one pymavlink URL "
        "per vehicle, comma-separated, as it prints them) instead of the in-process fdm.Fleet",
    )


def make_world(world: Any, env_config: Any, num_worlds: int) -> Any:
    """A world (a ``WorldKind``) from its typed config; the fleet world has one copy on ``fdm.Fleet``."""
    from uavnav.training_config import WorldKind

    if world is WorldKind.PARTICLE:
        from uavnav.envs.particle import ParticleEnv

        return ParticleEnv(env_config, num_worlds)
    from uavnav.commands.fleet_backends import make_inprocess_fleet
    from uavnav.envs.fleet import FleetEnv

    return FleetEnv(env_config, make_inprocess_fleet(env_config))


def make_env(config: Any, num_worlds: int) -> Any:
    """The world a ``TrainConfig`` names, with ``num_worlds`` parallel copies."""
    return make_world(config.world, config.env, num_worlds)


def make_mavlink_env(config: Any, urls: str) -> Any:
    """The fleet world of a ``TrainConfig`` over MAVLink, through ``gcs.mavlink_backend``."""
    from uavnav.commands.fleet_backends import make_mavlink_fleet
    from uavnav.envs.fleet import FleetEnv
    from uavnav.errors import UserError
    from uavnav.training_config import WorldKind

    if config.world is not WorldKind.FLEET:
        raise UserError(f"--mavlink: the {config.world.value} world has no vehicles; it needs world: fleet")
    return FleetEnv(
        config.env, make_mavlink_fleet(config.env, [u.strip() for u in urls.split(",") if u.strip()])
    )


def _config_name(path: Path) -> str:
    """How a model records its config: ``configs/train/NAME.yaml`` for shipped ones, else the path given."""
    from uavnav.training_config import shipped_config_path

    if path.resolve() == shipped_config_path(path.stem).resolve():
        return f"configs/train/{path.name}"
    return str(path)


def run(args: argparse.Namespace) -> int:
    import torch

    from uavnav.errors import StoppedByUser, UserError
    from uavnav.marl.run_dir import CONFIG_FILE
    from uavnav.marl.trainer import Trainer
    from uavnav.training_config import load_train_config

    torch.set_num_threads(1)  # tiny networks; thesis Table 5.3 trains with one thread
    if args.resume is not None:
        config_path = args.resume / CONFIG_FILE
        if not config_path.is_file():
            raise UserError(f"{args.resume}: not a run directory (no {CONFIG_FILE})")
        config, _ = load_train_config(str(config_path))
        trainer = Trainer.resume(
            config, _env_factory(config, args.mavlink), args.resume, _demonstrator(config)
        )
    else:
        config, path = load_train_config(args.config)
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {args.out}: cannot create the directory ({exc.strerror})") from None
        stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%d-%H%M%S")
        run_dir = args.out / f"{path.stem}-{stamp}"
        trainer = Trainer.start(
            config, _env_factory(config, args.mavlink), run_dir, _config_name(path), _demonstrator(config)
        )
    print(f"run directory: {trainer.run_dir}")
    resume_hint = f"continue with: uavnav train --resume {trainer.run_dir}" + (
        f" --mavlink {args.mavlink}" if args.mavlink else ""
    )
    _interrupt_on_sigterm()
    try:
        summary = trainer.run(show_progress=not args.no_progress)
    except KeyboardInterrupt:
        raise StoppedByUser(
            f"interrupted; the last checkpoint is kept, episodes since it are redone; {resume_hint}"
        ) from None
    except _lost_fleet_errors() as exc:
        raise UserError(f"lost the SITL fleet ({exc}); {resume_hint}") from None
    finally:
        backend = getattr(trainer.env, "backend", None)  # the fleet world's vehicles or MAVLink links
        if backend is not None:
            backend.close()
    last = summary.last_row
    print(
        f"trained {summary.episodes} episodes in {summary.wall_time_s:.0f} s: "
        f"success {last.get('success_rate', float('nan')):.1%}, "
        f"{last.get('collisions_per_1000_episodes', float('nan')):.0f} collisions per 1000 episodes "
        "(last interval); "
        f"model {summary.run_dir / 'model.pt'}"
    )
    return 0


def _interrupt_on_sigterm() -> None:
    """SIGTERM stops training the way Ctrl-C does: a one-line message and how to resume."""
    import signal

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)


def _lost_fleet_errors() -> tuple[type[Exception], ...]:
    """What a vanished or stuck MAVLink fleet raises while training over ``--mavlink``."""
    from gcs.link import LinkError
    from gcs.mavlink_backend import LockstepError

    return (LockstepError, LinkError)


def _env_factory(config: Any, mavlink_urls: str | None) -> Any:
    if mavlink_urls is None:
        return lambda b: make_env(config, b)
    return lambda _b: make_mavlink_env(config, mavlink_urls)


def _demonstrator(config: Any) -> Any:
    """The fleet world's scripted heading controller, for ``exploration.demonstration_episodes``."""
    from uavnav.contract import fleet_spec
    from uavnav.scripted import ScriptedHeadingPolicy
    from uavnav.training_config import WorldKind

    if config.world is not WorldKind.FLEET:
        return None
    return ScriptedHeadingPolicy(fleet_spec(config.num_agents, config.env.contract)).act
