"""An experiment's settings as tasks: run in this process, or in worker processes.

Each experiment module lists its independent reconstructions as tasks (``tasks``: plain,
picklable dicts, each naming the cases it needs under ``"cases"``), runs one (``run_task``:
its rows and the strands the figure draws) and puts the results together in table order
(``collect``, default :func:`concatenate`). Settings that share upstream stages (the
strands experiment's methods on one case, the texture variants on one G) are one task, so
they share one result cache wherever they run.

With ``jobs`` 1 every task runs here, one after another, on one pipeline whose cache they
share (and on the Case objects the caller loaded). With more, they run in ``jobs`` worker
processes (``concurrent.futures`` with the spawn context: a fresh interpreter per worker,
nothing of this process's Numba or OpenMP thread pools inherited). Workers times threads
is the core count: the pool lives inside :func:`thread_limits`, so every worker starts
with ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS`` and the BLAS and OpenCV counts set to
``cores // jobs`` before it imports numpy or Numba. A worker loads the cases from their
folders (built by the caller) and the database once, keeps one pipeline for the tasks it
gets, and sends back the task's result and its log lines; the parent logs them as tasks
finish and returns the results in task order, so the table, JSON and figure do not depend
on which worker finished first. The pipeline is deterministic per seed and thread count
(``tools/same-bytes.py``), so ``jobs`` changes only the seconds.
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass

#: The environment variables that set a worker's thread counts.
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


@dataclass(frozen=True)
class Setup:
    """What a worker needs besides the task: where the cases are and at which preset.

    Parameters
    ----------
    preset : str
    out : str
        The experiment's folder (its generated cases are under ``out/cases``).
    case_size, case_strands : int
        Photo size and truth strand count of the generated cases.
    """

    preset: str
    out: str
    case_size: int
    case_strands: int


def default_jobs() -> int:
    """Worker processes by default: one per core."""
    return os.cpu_count() or 1


@contextlib.contextmanager
def thread_limits(threads: int):
    """Set the :data:`THREAD_VARIABLES` to ``threads`` in this process's environment, for
    the processes it starts meanwhile; restore them after."""
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update({name: str(threads) for name in THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def concatenate(tasks: list, results: list, log=print) -> dict:
    """The results' rows one after another; their pictures (and other dicts) merged."""
    merged: dict = {"rows": []}
    for result in results:
        for key, value in result.items():
            if key == "rows":
                merged["rows"] += value
            else:
                merged.setdefault(key, {}).update(value)
    return merged


def run_tasks(module, tasks: list, setup: Setup, cases: dict, jobs: int = 1, pipeline=None,
              log=print) -> list:
    """Run ``module.run_task`` on each task; return the results in task order.

    Parameters
    ----------
    module : module
        The experiment's module (``run_task``).
    tasks : list of dict
        From ``module.tasks``; each names its cases under ``"cases"``.
    setup : Setup
    cases : dict of str to Case
        The cases, loaded (used when the tasks run here).
    jobs : int, default: 1
        Worker processes (at most one per task); 1 runs every task here.
    pipeline : Pipeline, optional
        With ``jobs`` 1: one whose result cache the tasks share (and add to).
    log : callable
        Gets each task's lines (as each task finishes).
    """
    jobs = max(1, min(int(jobs), len(tasks)))
    if jobs == 1:
        from hairstudio.core.pipeline import Pipeline
        from hairstudio.reconstruction import load_database

        database, pipeline = load_database("database"), pipeline or Pipeline()
        return [module.run_task(task, cases, setup.preset, database, pipeline, log)
                for task in tasks]
    threads = max(1, default_jobs() // jobs)
    log(f"{len(tasks)} tasks in {jobs} worker processes, {threads} Numba thread(s) each")
    with thread_limits(threads), ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_worker_run, module.__name__, setup, task) for task in tasks]
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    for line in future.result()[1]:
                        log(line)
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    return [future.result()[0] for future in futures]


#: A worker process's database, pipeline and cases, kept across its tasks.
_WORKER: dict = {}


def _worker_run(module_name: str, setup: Setup, task: dict) -> tuple:
    """In a worker: one task, with the worker's own pipeline; returns (result, log lines)."""
    from hairstudio.core.pipeline import Pipeline
    from hairstudio.experiments.cases import load_case
    from hairstudio.reconstruction import load_database

    if _WORKER.get("setup") != setup:
        _WORKER.clear()
        _WORKER.update(setup=setup, database=load_database("database"), pipeline=Pipeline(),
                       cases={})
    cases = _WORKER["cases"]
    for name in task["cases"]:
        if name not in cases:
            cases[name] = load_case(name, setup.out, setup.case_size, setup.case_strands)
    lines: list = []
    module = importlib.import_module(module_name)
    result = module.run_task(task, cases, setup.preset, _WORKER["database"], _WORKER["pipeline"],
                             lines.append)
    return result, lines
