"""The layering of DESIGN.md: the core never imports Qt, imports run one way."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "hairstudio"
QT_MODULES = ("PyQt6", "PySide6", "qtpy", "pyvistaqt", "superqt", "PyQt5")
# A layer may import the layers before it in this list, never those after it.
LAYERS = ["core", "io", "head", "render", "database", "stages", "eval"]


def imported_modules(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def test_no_qt_outside_the_gui():
    for path in PACKAGE.rglob("*.py"):
        if "gui" in path.relative_to(PACKAGE).parts:
            continue
        for module in imported_modules(path):
            assert module.split(".")[0] not in QT_MODULES, f"{path} imports {module}"


def test_layers_import_only_layers_above_them():
    for index, layer in enumerate(LAYERS):
        forbidden = set(LAYERS[index + 1:]) | {"gui", "cli", "reconstruction", "bench", "batch",
                                               "usd_export", "usd_check", "blender_import"}
        for path in (PACKAGE / layer).rglob("*.py"):
            for module in imported_modules(path):
                parts = module.split(".")
                if parts[0] == "hairstudio" and len(parts) > 1:
                    assert parts[1] not in forbidden, f"{path} imports {module}"


def test_pipeline_runs_without_qt_loaded():
    code = ("import sys, hairstudio.stages.graph, hairstudio.reconstruction; "
            "bad = [m for m in sys.modules if m.split('.')[0] in %r]; "
            "assert not bad, bad" % (QT_MODULES,))
    subprocess.run([sys.executable, "-c", code], check=True)
