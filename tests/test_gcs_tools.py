"""The measuring tools of issue 7 run end to end: tools/gcs_loop_eval.py (in-process against the
GCS loop, episode after episode on one machine) and python -m gcs.mission_bench."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_the_loop_eval_flies_episode_after_episode_through_lossy_px4_links(tmp_path: Path) -> None:
    result = run(
        "tools/gcs_loop_eval.py",
        *("--model", "fleet-n3-safe-maddpg", "--episodes", "2", "--speedup", "3", "--personality", "px4"),
        *("--loss", "0.1", "--delay-ms", "20", "--port", "27760", "--out", str(tmp_path), "--json"),
    )
    assert result.returncode == 0, result.stderr[-2000:]
    figures = json.loads(result.stdout)
    assert (figures["personality"], figures["loss"], figures["delay_ms"]) == ("px4", 0.1, 20.0)
    assert sum(figures["gcs_exit_code_counts"].values()) == 2
    assert 0.0 <= figures["gcs_all_reached_rate"] <= 1.0
    assert 0.5 < figures["gcs_min_vehicle_clock_pace"] <= 1.05
    assert figures["guard"] and set(figures["gcs_guard_holds"]) == {"separation", "fence"}
    assert sorted(p.name for p in tmp_path.glob("episode-*.yaml")) == ["episode-7.yaml", "episode-8.yaml"]


def test_the_mission_bench_prints_the_issue_figures(tmp_path: Path) -> None:
    mission = ROOT / "configs" / "missions" / "three-uav.yaml"
    result = run(
        "-m", "gcs.mission_bench", "--mission", str(mission), "--speedup", "3", "--port", "26760",
        "--out", str(tmp_path), "--json",
    )  # fmt: skip
    figures = json.loads(result.stdout)
    assert result.returncode == figures["exit_code"] == 0, result.stderr[-2000:]
    assert figures["all_reached"] and not figures["separation_violation"]
    assert all(isinstance(count, int) for count in figures["guard_holds"].values())
    assert (tmp_path / "summary.json").is_file()
