"""The window's own files: recent projects, settings, and the autosave after a crash. Qt-free.

They live in ``$HAIRSTUDIO_STATE``, else ``$XDG_STATE_HOME/hairstudio``, else
``~/.local/state/hairstudio``. ``settings.json`` holds the recent files and settings
(``autosave_seconds``: the autosave's interval, default 60; ``hair_shading``: View > Hair
shading, default true). The autosave is ``autosave.hairstudio``; ``autosave.lock``
holds the process id of the window writing it. A clean exit removes both, so an autosave
whose writer is gone is the work of a window that crashed, and the next start offers it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from hairstudio.io.atomic import atomic_write

MAX_RECENT = 8
#: Seconds between autosaves unless the ``autosave_seconds`` setting says otherwise.
DEFAULT_AUTOSAVE_SECONDS = 60.0


def state_dir() -> Path:
    if os.environ.get("HAIRSTUDIO_STATE"):
        return Path(os.environ["HAIRSTUDIO_STATE"])
    base = os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state"
    return Path(base) / "hairstudio"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class AppState:
    """Recent files, settings and the autosave.

    Parameters
    ----------
    folder : str or os.PathLike, optional
        Default :func:`state_dir`.
    """

    def __init__(self, folder=None):
        self.folder = Path(folder) if folder is not None else state_dir()
        self._settings_path = self.folder / "settings.json"

    @property
    def autosave_path(self) -> Path:
        return self.folder / "autosave.hairstudio"

    @property
    def _lock_path(self) -> Path:
        return self.folder / "autosave.lock"

    # --- settings ------------------------------------------------------------------
    def settings(self) -> dict:
        try:
            value = json.loads(self._settings_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return value if isinstance(value, dict) else {}

    def update(self, **values) -> None:
        settings = self.settings()
        settings.update(values)
        self.folder.mkdir(parents=True, exist_ok=True)
        with atomic_write(self._settings_path, "w") as handle:
            handle.write(json.dumps(settings, indent=1) + "\n")

    def autosave_seconds(self) -> float:
        """Seconds between autosaves: the ``autosave_seconds`` setting (at least 1), else 60."""
        value = self.settings().get("autosave_seconds", DEFAULT_AUTOSAVE_SECONDS)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 1:
            return DEFAULT_AUTOSAVE_SECONDS
        return float(min(value, 24 * 3600))

    def hair_shading(self) -> bool:
        """View > Hair shading as last set (the ``hair_shading`` setting; default on)."""
        value = self.settings().get("hair_shading", True)
        return value if isinstance(value, bool) else True

    def recent(self) -> list[str]:
        return [p for p in self.settings().get("recent", []) if Path(p).exists()]

    def add_recent(self, path) -> None:
        path = str(Path(path).resolve())
        recent = [path] + [p for p in self.settings().get("recent", []) if p != path]
        self.update(recent=recent[:MAX_RECENT])

    # --- autosave ------------------------------------------------------------------
    def claim_autosave(self) -> None:
        """Mark the autosave as this process's (call after offering a crashed one)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        self._lock_path.write_text(str(os.getpid()), encoding="utf-8")

    def crashed_autosave(self) -> Path | None:
        """The autosave of a window that did not close cleanly, if any."""
        if not self.autosave_path.is_file():
            return None
        try:
            pid = int(self._lock_path.read_text(encoding="utf-8").strip())
        except (OSError, ValueError):
            return self.autosave_path
        if _alive(pid):
            return None  # a running window (maybe this process's) owns it
        return self.autosave_path

    def release_autosave(self) -> None:
        """A clean exit: nothing to restore next time."""
        for path in (self.autosave_path, self._lock_path):
            try:
                path.unlink()
            except FileNotFoundError:
                pass
