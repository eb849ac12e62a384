"""A terminal progress bar for pipeline runs (tqdm), one bar per stage."""

from __future__ import annotations

import sys

from tqdm import tqdm


class StageProgressBar:
    """Shows each stage's progress on stderr; call it with each StageEvent.

    Parameters
    ----------
    enabled : bool, default: True
        False prints nothing (for --quiet and tests).
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._bar = None
        self._node = None

    def __call__(self, event) -> None:
        if not self.enabled:
            return
        if event.node != self._node:
            self.close()
            self._node = event.node
            self._bar = tqdm(total=100, desc=f"{event.node:>10}", file=sys.stderr, leave=True,
                             bar_format="{desc} |{bar}| {percentage:3.0f}% {elapsed} {postfix}")
        self._bar.n = int(round(100 * min(1.0, max(0.0, event.progress.fraction))))
        message = "cached" if event.cached else event.progress.message
        self._bar.set_postfix_str(message[:50], refresh=False)
        self._bar.refresh()
        if event.seconds is not None:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self._node = None
