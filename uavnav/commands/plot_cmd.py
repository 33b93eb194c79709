"""``uavnav plot``: draw the thesis figures from run directories or flight logs"""

import argparse
import sys
from pathlib import Path

NAME = "plot"
SUMMARY = "draw the thesis figures from run directories or flight logs"
DESCRIPTION = """\
Draw the thesis figures as PNG files.

For training run directories (from 'uavnav train'): mean training reward (Fig 6.1), collisions
per 1000 episodes over training (6.2), training collisions against N (6.3), test-time collisions
against N averaged over --test-runs evaluation runs of each run's model (6.4), and the
trajectories of each run's best- and worst-reward test episodes (6.5-6.8).
For fleet-world run directories: Sec. 6.2's figures instead (Figs 6.9-6.15: training reward,
test-time collisions of each model over --test-runs runs, pitch and yaw of an evaluation episode,
current vs target Q, policy and value loss, 3D trajectories).
A flight log (a directory holding flight.csv, or the file itself) is drawn by the flight plots.

examples:
  uavnav plot runs/particle-n3-maddpg-* runs/particle-n3-safe-maddpg-* --out figures
  uavnav plot logs/flight-20260101-120000 --out figures
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="run directories or flight logs")
    parser.add_argument(
        "--out", type=Path, default=Path("figures"), metavar="DIR", help="output folder (default: figures)"
    )
    parser.add_argument("--test-episodes", type=int, default=200, help="episodes per test run (default: 200)")
    parser.add_argument(
        "--test-runs", type=int, default=5, help="test runs per model for Fig 6.4 (default: 5)"
    )
    parser.add_argument(
        "--seed", type=int, default=500_000, help="seed of the first test episode (default: 500000)"
    )


def _is_flight_log(path: Path) -> bool:
    return path.name == "flight.csv" or (path / "flight.csv").is_file()


def run(args: argparse.Namespace) -> int:
    import torch

    from uavnav.errors import UserError

    torch.set_num_threads(1)
    written: list[Path] = []
    flight_logs = [p for p in args.paths if _is_flight_log(p)]
    run_dirs = [p for p in args.paths if not _is_flight_log(p)]
    for path in args.paths:
        if not path.exists():
            raise UserError(f"{path}: no such run directory or flight log")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {args.out}: cannot create the directory ({exc.strerror})") from None
    if flight_logs:
        from uavnav.flight_plots import plot_flight_log

        for path in flight_logs:
            written.extend(plot_flight_log(path, args.out))
    if run_dirs:
        from uavnav.commands.fleet_run_plots import is_fleet_run, plot_fleet_runs

        fleet_runs = [p for p in run_dirs if is_fleet_run(p)]
        if fleet_runs:
            if args.test_runs < 1 or args.test_episodes < 1:
                raise UserError("--test-runs and --test-episodes must be >= 1")
            written.extend(
                plot_fleet_runs(fleet_runs, args.out, args.test_runs, args.test_episodes, args.seed)
            )
        particle_runs = [p for p in run_dirs if p not in fleet_runs]
        if particle_runs:
            written.extend(_plot_runs(particle_runs, args))
    for path in written:
        print(path)
    return 0


def _plot_runs(run_dirs: list[Path], args: argparse.Namespace) -> list[Path]:
    from uavnav import plots
    from uavnav.commands.train_cmd import make_env
    from uavnav.errors import UserError
    from uavnav.evaluation import evaluate
    from uavnav.marl.run_dir import CONFIG_FILE, MODEL_FILE, read_metrics
    from uavnav.policy import load_model
    from uavnav.training_config import WorldKind, load_train_config

    if args.test_runs < 1 or args.test_episodes < 1:
        raise UserError("--test-runs and --test-episodes must be >= 1")
    runs = []
    reports: dict[tuple[str, int], list] = {}
    written: list[Path] = []
    args.out.mkdir(parents=True, exist_ok=True)
    for run_dir in run_dirs:
        if not (run_dir / CONFIG_FILE).is_file():
            raise UserError(f"{run_dir}: not a training run directory (no {CONFIG_FILE})")
        config, _ = load_train_config(str(run_dir / CONFIG_FILE))
        rows = read_metrics(run_dir)
        if not rows:
            raise UserError(f"{run_dir}: metrics.csv has no rows yet")
        algorithm, n = config.algorithm.value, config.num_agents
        label = f"{algorithm} N={n}"
        runs.append(plots.RunCurves(label, algorithm, n, rows))
        if not (run_dir / MODEL_FILE).is_file():
            continue
        model = load_model(str(run_dir / MODEL_FILE))
        env = make_env(config, min(100, args.test_episodes) if config.world is WorldKind.PARTICLE else 1)
        for index in range(args.test_runs):
            progress = f"test run {index + 1}/{args.test_runs} ({args.test_episodes} episodes)"
            print(f"{run_dir.name}: {progress}", file=sys.stderr)
            report = evaluate(
                model, env, args.test_episodes, args.seed + 10_000 * index, keep_traces=index == 0
            )
            reports.setdefault((algorithm, n), []).append(report)
            if index == 0 and report.best is not None and report.worst is not None:
                stem = f"{run_dir.name}"
                written.append(
                    plots.plot_trajectory(
                        report.best,
                        f"Maximum reward ({label})",
                        args.out / f"fig6_5_7_best_reward_{stem}.png",
                    )
                )
                written.append(
                    plots.plot_trajectory(
                        report.worst,
                        f"Minimum reward ({label})",
                        args.out / f"fig6_6_8_worst_reward_{stem}.png",
                    )
                )
    written.extend(plots.plot_training_figures(runs, args.out))
    if reports:
        written.append(plots.plot_test_collisions(reports, args.out))
    return written
