"""Run a batch on dask.distributed: a LocalCluster here, or an existing cluster's scheduler.

Each subject is one task (:func:`hairstudio.batch.tasks.reconstruct_subject`); a subject
whose output folder records its current input hash is skipped; the table of every subject
(``subject``, ``status``, ``seconds``, ``iou``, ``error``) is written as ``OUT/batch.json``
and ``OUT/batch.csv`` (atomically) at the end. A worker that dies mid-task is replaced (its
nanny restarts it) and the scheduler runs the task again elsewhere; a task whose workers
die :data:`ALLOWED_FAILURES` + 1 times while running it is recorded as failed. Subjects are
handed to the cluster one per worker thread (:func:`run_tasks`), so a death is charged to
the subject that was running, not to the ones waiting behind it.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Callable

from hairstudio import __version__
from hairstudio.batch.subjects import find_subjects, input_hash
from hairstudio.batch.tasks import PARTIAL_GLOB, done_before, mean_iou, one_line, reconstruct_subject
from hairstudio.core.errors import InputError
from hairstudio.io.atomic import atomic_write

#: Times a task may be lost with its worker before it is recorded as failed (dask's default).
ALLOWED_FAILURES = 3
#: Columns of ``batch.csv`` (and keys of each row of ``batch.json``).
COLUMNS = ("subject", "status", "seconds", "iou", "error")


#: dask settings while a batch runs. Worker processes come from a fork server: a spawned
#: worker runs the interpreter's finalisation at exit, and with every stage's libraries
#: loaded that ends in "malloc_consolidate(): unaligned fastbin chunk detected" about
#: every other time (harmless to the results, but alarming); forked children skip it.
#: The nanny does not set ``MALLOC_TRIM_THRESHOLD_`` (it also turns off glibc's adaptive
#: mmap threshold, so every large numpy temporary is mapped and faulted in afresh: 5 of a
#: subject's 21 CPU seconds at ``preview`` were the kernel's, 0.7 without), and the
#: workers' statistical profiler (a thread walking every stack each 10 ms) is off.
DASK_CONFIG = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
               "distributed.worker.multiprocessing-method": "forkserver",
               "distributed.worker.profile.enabled": False,
               "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                                                       "OPENBLAS_NUM_THREADS": 1}}


def local_cluster(workers: int | None = None):
    """A LocalCluster of worker processes, one thread each, sharing this machine's cores.

    Each worker's numba (and BLAS/OpenMP) gets ``cores // workers`` threads, so workers times
    threads is the core count. Create and use it within ``dask.config.set(DASK_CONFIG)``.
    """
    from distributed import LocalCluster

    cores = os.cpu_count() or 1
    workers = max(1, int(workers or cores))
    threads = str(max(1, cores // workers))
    env = {"NUMBA_NUM_THREADS": threads, "OMP_NUM_THREADS": threads,
           "OPENBLAS_NUM_THREADS": threads, "MKL_NUM_THREADS": threads,
           "OPENCV_FOR_THREADS_NUM": threads}
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=None, env=env, silence_logs=logging.ERROR)


def _task_options(defaults: dict, subject) -> dict:
    options = {k: v for k, v in defaults.items() if v is not None}
    options.update(subject.options)
    return options


def run_batch(subjects_path, out, preset: str = "preview", scheduler: str | None = None,
              workers: int | None = None, options: dict | None = None, progress: bool = True) -> dict:
    """Reconstruct every subject of ``subjects_path`` into ``out``.

    Parameters
    ----------
    subjects_path : str or os.PathLike
        A folder of projects or a manifest (:func:`hairstudio.batch.subjects.find_subjects`).
    out : str or os.PathLike
        The output folder: ``out/<subject>/`` per subject, ``batch.json``, ``batch.csv``.
        With ``scheduler``, a path every worker can write.
    preset : {"preview", "full"}
    scheduler : str, optional
        An existing scheduler's address (``tcp://host:8786``); default a LocalCluster.
    workers : int, optional
        The LocalCluster's worker processes (default: the core count).
    options : dict, optional
        Options of :func:`hairstudio.reconstruction.reconstruct` for every subject
        (``seed``, ``strands``, ``shape``, ``texture``, ``strands_method``); a manifest's
        per-subject values win.
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    dict
        The ``batch.json`` document: ``subjects`` (the rows, in the subjects' order),
        ``counts`` by status, ``seconds``, ``workers``, ``scheduler``.
    """
    started = time.perf_counter()
    subjects = find_subjects(subjects_path)
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(out, f"cannot make the output folder: {error.strerror or error}") from error
    _remove_partials(out)
    defaults = dict(options or {})
    rows, todo = {}, []
    for subject in subjects:
        task_options = _task_options(defaults, subject)
        digest = input_hash(subject, preset, task_options)
        report = done_before(out / subject.name, digest)
        if report is not None:
            rows[subject.name] = {"subject": subject.name, "status": "skipped", "seconds": 0.0,
                                  "iou": mean_iou(report), "error": ""}
        else:
            todo.append((subject, task_options, digest))
    worker_count = None
    if todo:
        if scheduler is None and any(o.get("shape", "database") == "database" for _, o, _ in todo):
            from hairstudio.reconstruction import load_database

            load_database("database")  # built once here, not by every worker at once
        task_rows, worker_count = run_tasks(todo, out, preset, scheduler, workers, progress)
        rows.update(task_rows)
    _remove_partials(out)
    document = {"format": "hairstudio-batch", "version": 1, "hairstudio": __version__,
                "preset": preset, "scheduler": scheduler or "local", "workers": worker_count,
                "seconds": round(time.perf_counter() - started, 2),
                "counts": {status: sum(r["status"] == status for r in rows.values())
                           for status in ("done", "failed", "skipped")},
                "subjects": [rows[s.name] for s in subjects]}
    write_tables(out, document)
    return document


def run_tasks(todo: list, out: Path, preset: str, scheduler: str | None, workers: int | None,
              progress: bool) -> tuple[dict, int]:
    """Run ``(subject, options, digest)`` tasks on a cluster; returns rows by name and the
    number of workers.

    Only as many subjects as the cluster has worker threads are handed to it at a time, the
    next one whenever one finishes. dask sends every submitted task to a worker at once
    (subjects are independent tasks, which its scheduler does not hold back), so with all
    of them submitted each worker held its share in a queue, and a worker that died charged
    each of them with its death: after :data:`ALLOWED_FAILURES` + 1 deaths a subject that
    had never started was recorded as failed. Handed out one per thread, a death charges
    the subject that was running (and rarely one just handed to that worker), which the
    scheduler runs again on another worker.
    """
    import dask
    from distributed import Client, as_completed

    with dask.config.set(DASK_CONFIG):
        cluster = local_cluster(workers) if scheduler is None else None
        client = Client(scheduler or cluster, set_as_default=False)
        try:
            client.wait_for_workers(1, timeout=120)
            worker_count = len(client.scheduler_info(n_workers=-1)["workers"])
            waiting = list(todo)
            futures: dict = {}

            def hand_out(completed) -> None:
                threads = max(1, sum(client.nthreads().values()))
                running = sum(not future.done() for future in futures)
                for _ in range(min(threads - running, len(waiting))):
                    subject, options, digest = waiting.pop(0)
                    future = client.submit(reconstruct_subject, subject.name, subject.cameras,
                                           str(out.resolve()), preset, options, digest,
                                           subject.photos, key=f"hairstudio-{subject.name}-{digest[:12]}",
                                           pure=False)
                    futures[future] = subject.name
                    completed.add(future)

            completed = as_completed(loop=client.loop)
            hand_out(completed)
            return _gather(completed, futures, len(todo), progress,
                           lambda: hand_out(completed)), worker_count
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def _gather(completed, futures: dict, total: int, progress: bool,
            on_finished: Callable[[], None] = lambda: None) -> dict:
    """Each finished future's row; a task lost with its workers is a failed row.

    ``on_finished`` is called after each finished task (to hand out the next ones).
    """
    from tqdm import tqdm

    rows = {}
    bar = tqdm(total=total, desc="subjects", file=sys.stderr, disable=not progress,
               unit="subject")
    try:
        for future in completed:
            name = futures[future]
            try:
                row = future.result()
            except Exception as error:  # noqa: BLE001 - KilledWorker and the like
                row = {"subject": name, "status": "failed", "seconds": 0.0, "iou": None,
                       "error": one_line(error)}
            rows[name] = row
            bar.set_postfix_str(f"{name} {row['status']}", refresh=False)
            bar.update(1)
            on_finished()
    finally:
        bar.close()
    return rows


def _remove_partials(out: Path) -> None:
    """Remove the hidden folders of subjects that never finished (a crash, a killed worker)."""
    for folder in out.glob(PARTIAL_GLOB):
        shutil.rmtree(folder, ignore_errors=True)


def write_tables(out: Path, document: dict) -> None:
    """``batch.json`` (the whole document) and ``batch.csv`` (one row per subject)."""
    with atomic_write(out / "batch.json", "w") as handle:
        handle.write(json.dumps(document, indent=2) + "\n")
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in document["subjects"]:
        writer.writerow({**row, "iou": "" if row.get("iou") is None else row["iou"]})
    with atomic_write(out / "batch.csv", "w") as handle:
        handle.write(text.getvalue())


def format_table(document: dict) -> str:
    """The table ``hairstudio batch`` prints at the end."""
    lines = [f"{'subject':<20} {'status':<8} {'seconds':>8} {'iou':>6}  error"]
    for row in document["subjects"]:
        iou = "" if row.get("iou") is None else f"{row['iou']:.3f}"
        lines.append(f"{row['subject']:<20} {row['status']:<8} {row['seconds']:>8.1f} {iou:>6}  "
                     f"{row.get('error', '')}")
    counts = document["counts"]
    lines.append(f"{counts['done']} done, {counts['failed']} failed, {counts['skipped']} skipped "
                 f"in {document['seconds']:.1f} s on {document['workers'] or 0} workers "
                 f"({document['scheduler']})")
    return "\n".join(lines)
