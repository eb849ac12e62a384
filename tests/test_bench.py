"""The benchmark's measuring tools (the benchmark itself runs outside the suite)."""

import time

import numpy as np
import pytest

from hairstudio.bench import PeakMemory, RssSampler, format_table


def _peak_of_allocating(memory, megabytes: int, hold: float = 0.0) -> int:
    memory.reset()
    before = memory.peak
    block = np.ones(megabytes * 2**20 // 8)  # touched: resident
    time.sleep(hold)  # long enough for a sampling thread to see it
    del block
    return memory.peak - before


def test_peak_memory_sees_a_freed_allocation_and_resets():
    with PeakMemory() as memory:
        if memory._sampler is not None:
            pytest.skip("/proc/self/clear_refs cannot be written here (the fallback's test runs)")
        memory.reset()
        before = memory.peak
        grown = _peak_of_allocating(memory, 200)
        assert 190 * 2**20 < grown < 260 * 2**20
        assert memory.peak > before + 190 * 2**20  # freed, the peak stays
        memory.reset()
        assert memory.peak < before + 100 * 2**20  # reset: the old peak is gone
        assert _peak_of_allocating(memory, 1) < 50 * 2**20


def test_peak_memory_falls_back_to_sampling(monkeypatch):
    monkeypatch.setattr(PeakMemory, "_reset_mark", staticmethod(lambda: False))
    with PeakMemory() as memory:
        assert isinstance(memory._sampler, RssSampler)
        assert _peak_of_allocating(memory, 200, hold=0.1) > 150 * 2**20
        memory.reset()
        assert memory.peak < memory._sampler.rss() + 50 * 2**20  # the old peak is gone


def test_table_has_every_stage_and_the_total():
    run = {"seconds": {"load": 0.5, "retrieve": 0.25, "total": 1.0},
           "peak": {"retrieve": 2**30}, "pause": {"retrieve": 0.1}, "cpu": {"retrieve": 0.4}}
    table = format_table({"preview": run}).splitlines()
    assert table[0].startswith("| stage | preview s |")
    rows = {line.split(" | ")[0][2:]: line for line in table[2:]}
    assert "| 0.25 | 0.4 | 1024 | 0.10 |" in rows["retrieve"]
    assert rows["total"].startswith("| total | 1.00 |")
