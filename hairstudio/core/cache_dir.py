"""The user's cache folder for what hairstudio builds once and keeps (database, reference head)."""

from __future__ import annotations

import os
from pathlib import Path

#: Environment variable naming the cache folder.
ENV_CACHE = "HAIRSTUDIO_CACHE"


def default_cache_dir() -> Path:
    """``$HAIRSTUDIO_CACHE``, else ``$XDG_CACHE_HOME/hairstudio``, else ``~/.cache/hairstudio``.

    Not created here.
    """
    if os.environ.get(ENV_CACHE):
        return Path(os.environ[ENV_CACHE]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hairstudio"
