"""The window fuzzed: random valid user actions with fixed seeds (see ``fuzzing.py``).

Three seeds of :data:`ACTIONS` actions each at ``preview`` on the small sample; every action
is followed by the fuzzer's checks (no uncaught exception, no Qt warning about a deleted
object, the event loop answering within a second, a consistent model and undo stack).
``tools/fuzz-window.py`` runs more. ``HAIRSTUDIO_FUZZ_ACTIONS`` and ``HAIRSTUDIO_FUZZ_SEEDS``
(comma-separated) change the amount.
"""

import os

import pytest

from fuzzing import WindowFuzzer, reset_params
from guitools import needs_display, report

pytestmark = needs_display
ACTIONS = int(os.environ.get("HAIRSTUDIO_FUZZ_ACTIONS", "150"))
SEEDS = [int(s) for s in os.environ.get("HAIRSTUDIO_FUZZ_SEEDS", "1,2,3").split(",")]


@pytest.mark.parametrize("seed", SEEDS)
def test_random_actions_never_break_the_window(window, qtbot, tmp_path, seed):
    fuzzer = WindowFuzzer(window, seed, tmp_path, qtbot)
    try:
        numbers = fuzzer.run(ACTIONS)
    finally:
        reset_params(window)
    report(f"fuzz-seed-{seed}", **numbers)
    assert numbers["actions"] == ACTIONS
