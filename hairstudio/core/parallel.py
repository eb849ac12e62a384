"""Independent work on several threads at once, the numba threads shared out among them."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence


def in_parallel(tasks: Sequence[Callable[[], object]]) -> list:
    """``[task() for task in tasks]``, several at a time.

    The numba threads are shared out: with 2 of them, two tasks run at once with one numba
    thread each instead of one task with two. Each task is then one thread's from start to
    end, so its serial parts (projecting, binning, numpy and OpenCV steps, PNG encoding)
    overlap the other's, and no kernel's threads wait for each other at the end of a
    parallel loop while another thread holds a core. With one numba thread (a batch
    worker, a background node) the tasks run one after another on this thread.

    The results come back in ``tasks``' order, so whatever the caller sums over them is
    summed in the same order whatever the number of threads. The tasks must not change
    shared state.
    """
    import numba

    tasks = list(tasks)
    threads = numba.get_num_threads()
    workers = max(1, min(len(tasks), threads))
    if workers == 1:
        return [task() for task in tasks]

    def alone(task):
        numba.set_num_threads(max(1, threads // workers))  # this thread's own setting
        return task()

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="hairstudio-work") as pool:
        return list(pool.map(alone, tasks))


def each_view_in_parallel(work: Callable, names: Sequence) -> list:
    """``[work(name) for name in names]``, several views at a time (:func:`in_parallel`)."""
    return in_parallel([lambda name=name: work(name) for name in names])
