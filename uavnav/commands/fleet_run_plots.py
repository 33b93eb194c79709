"""``uavnav plot`` for fleet-world run directories: evaluate each run's model, draw Sec. 6.2's figures.

Kept apart from ``plot_cmd`` (the particle world's figures) so the CLI layer builds the fleet world
(which imports ``fdm``) and :mod:`uavnav.plots_fleet` only draws.
"""

import sys
from pathlib import Path

import yaml


def is_fleet_run(run_dir: Path) -> bool:
    """True for a training run directory whose config names the fleet world."""
    from uavnav.marl.run_dir import CONFIG_FILE

    path = run_dir / CONFIG_FILE
    if not path.is_file():
        return False
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and data.get("world") == "fleet"


def plot_fleet_runs(
    run_dirs: list[Path], out_dir: Path, test_runs: int, test_episodes: int, seed: int
) -> list[Path]:
    """Figs 6.9-6.15 for fleet runs; each model is evaluated ``test_runs`` times from ``seed``."""
    from uavnav import plots_fleet
    from uavnav.commands.train_cmd import make_env
    from uavnav.evaluation import EvalReport, evaluate
    from uavnav.marl.run_dir import CONFIG_FILE, MODEL_FILE, read_metrics
    from uavnav.plots import RunCurves
    from uavnav.policy import load_model
    from uavnav.training_config import load_train_config

    runs: list[RunCurves] = []
    labelled: list[tuple[str, EvalReport]] = []
    flights: dict[str, plots_fleet.EpisodeFlight] = {}
    for run_dir in run_dirs:
        config, _ = load_train_config(str(run_dir / CONFIG_FILE))
        label = f"{config.algorithm.value} N={config.num_agents}"
        rows = read_metrics(run_dir)
        if rows:
            runs.append(RunCurves(label, config.algorithm.value, config.num_agents, rows))
        if not (run_dir / MODEL_FILE).is_file():
            continue
        model = load_model(str(run_dir / MODEL_FILE))
        env = make_env(config, 1)
        for index in range(test_runs):  # minutes for the fleet: say where it is
            progress = f"test run {index + 1}/{test_runs} ({test_episodes} episodes)"
            print(f"{run_dir.name}: {progress}", file=sys.stderr)
            labelled.append((label, evaluate(model, env, test_episodes, seed + 10_000 * index)))
        flight_label = label if label not in flights else f"{label} {run_dir.name}"
        flights[flight_label] = plots_fleet.fly_episode(model, env, seed)
    return plots_fleet.plot_fleet_figures(runs, plots_fleet.group_reports(labelled), flights, out_dir)
