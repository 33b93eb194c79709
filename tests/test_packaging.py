"""A non-editable install ships the package data: JSBSim models, configs, trained checkpoints."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def shipped_source_files() -> dict[str, Path]:
    """Wheel path -> source file, for every data file the distribution must carry."""
    wanted: dict[str, Path] = {}
    for pattern in ("*.yaml", "*/*.yaml"):
        for path in (ROOT / "configs").glob(pattern):
            wanted["uavnav/configs/" + path.relative_to(ROOT / "configs").as_posix()] = path
    for pattern in ("**/*.xml", "*.yaml"):
        for path in (ROOT / "fdm" / "data").glob(pattern):
            wanted[path.relative_to(ROOT).as_posix()] = path
    for path in (ROOT / "uavnav" / "models").glob("*.pt"):
        wanted[path.relative_to(ROOT).as_posix()] = path
    return wanted


def test_wheel_carries_every_data_file(tmp_path: Path) -> None:
    # build from a copy, so the build leaves nothing (build/, *.egg-info) in the source tree
    source = tmp_path / "source"
    shutil.copytree(
        ROOT,
        source,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "build", "runs", "*.egg-info", "__pycache__", ".*_cache"
        ),
    )
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(source),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("uavnav-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    wanted = shipped_source_files()
    assert "fdm/data/aircraft/mavic/mavic.xml" in wanted
    missing = sorted(name for name in wanted if name not in names)
    assert not missing, missing
