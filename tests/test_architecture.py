"""The layering of DESIGN.md, as import-linter contracts (``setup.cfg``'s ``[importlinter]``):
the core imports nothing of ours, io and render know no stages, the stages follow the
paper's sections, nothing but the command line imports the gui, no Qt outside the gui,
and no two modules import each other."""

import subprocess
import sys
from pathlib import Path

from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parent.parent
QT_MODULES = ("PyQt6", "PySide6", "qtpy", "pyvistaqt", "superqt", "PyQt5")


def test_import_contracts_are_kept(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    status = lint_imports(config_filename=str(ROOT / "setup.cfg"), no_cache=True, no_logo=True)
    output = capsys.readouterr().out
    assert status == 0, output
    assert "0 broken" in output and output.count("KEPT") >= 9, output


def test_pipeline_runs_without_qt_loaded():
    code = ("import sys, hairstudio.stages.graph, hairstudio.reconstruction; "
            "bad = [m for m in sys.modules if m.split('.')[0] in %r]; "
            "assert not bad, bad" % (QT_MODULES,))
    subprocess.run([sys.executable, "-c", code], check=True)
