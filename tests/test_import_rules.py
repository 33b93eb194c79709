"""DESIGN.md import rules, enforced on the source tree.

fdm never imports uavnav or gcs; gcs never imports fdm; uavnav imports fdm or gcs only inside
functions of the CLI layer (uavnav/cli.py and uavnav/commands/).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> list[tuple[str, bool]]:
    """(top-level package imported, whether the import sits inside a function) for each import."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                found.extend((alias.name.split(".")[0], inside) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                found.append((child.module.split(".")[0], inside))
            visit(child, inside)

    visit(tree, False)
    return found


def _sources(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package, forbidden", [("fdm", {"uavnav", "gcs"}), ("gcs", {"fdm"})])
def test_package_never_imports_forbidden(package: str, forbidden: set[str]) -> None:
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in _sources(package)
        for name, _ in _imports(path)
        if name in forbidden
    ]
    assert not offenders, offenders


def test_uavnav_imports_fdm_and_gcs_only_inside_cli_functions() -> None:
    cli_layer = {ROOT / "uavnav" / "cli.py", *(ROOT / "uavnav" / "commands").glob("*.py")}
    offenders = []
    for path in _sources("uavnav"):
        for name, in_function in _imports(path):
            if name in {"fdm", "gcs"} and not (in_function and path in cli_layer):
                offenders.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not offenders, offenders


def test_the_rule_checker_sees_function_level_imports(tmp_path: Path) -> None:
    sample = tmp_path / "sample.py"
    sample.write_text("import numpy\n\ndef f():\n    from gcs import links\n", encoding="utf-8")
    assert _imports(sample) == [("numpy", False), ("gcs", True)]
