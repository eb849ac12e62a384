"""What a worker runs for one subject: its reconstruction, written atomically.

A subject given as photos alone is first made a project, as ``hairstudio new`` does, in
``project/`` inside its output folder (the photos upright, first-guess masks and cameras:
open ``OUT/<name>/project/cameras.json`` in the window to check or fix them), then
reconstructed from it.

The reconstruction goes into a hidden folder beside the subject's (``OUT/.<name>.partial-*``)
that is renamed onto ``OUT/<name>`` only when complete, with ``batch-input.json`` (the
input hash) inside, so a crash, a killed worker or Ctrl+C never leaves a folder that looks
done. A subject that fails gives a row with its one-line error; the task itself does not
raise.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import uuid
from pathlib import Path

from hairstudio.core.errors import InputError
from hairstudio.io.atomic import atomic_write

#: The file in a subject's output folder that records the inputs it was made from.
STAMP_NAME = "batch-input.json"
#: Hidden folders a subject is written into before it is renamed into place.
PARTIAL_GLOB = ".*.partial-*"


def mean_iou(report: dict) -> float | None:
    """The mean over the views of the strands' mask IoU in ``report.json``, else None."""
    ious = [view["iou"] for view in report.get("views", {}).values() if "iou" in view]
    return round(sum(ious) / len(ious), 4) if ious else None


def done_before(folder: Path, digest: str) -> dict | None:
    """The report of a subject folder made from inputs with hash ``digest``, else None."""
    try:
        stamp = json.loads((folder / STAMP_NAME).read_text(encoding="utf-8"))
        report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return report if stamp.get("input_hash") == digest else None


def one_line(error: BaseException) -> str:
    """An error as one line: an InputError's own message, else ``Type: message``."""
    text = str(error) if isinstance(error, InputError) else f"{type(error).__name__}: {error}"
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def replace_folder(partial: Path, final: Path) -> None:
    """Move a complete folder onto ``final``, removing what was there."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(final, old)
    os.replace(partial, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


#: The project a subject's photos are made into, inside its output folder.
PROJECT_FOLDER = "project"


def reconstruct_subject(name: str, cameras: str, out_root: str, preset: str, options: dict,
                        digest: str, photos=()) -> dict:
    """Reconstruct one subject into ``out_root/name``; returns its row of the batch table.

    Parameters
    ----------
    name, cameras : str
        The subject's name and its ``cameras.json``.
    out_root : str
        The batch's output folder (on a cluster: a path every worker sees).
    preset : str
    options : dict
        Keyword arguments of :func:`hairstudio.reconstruction.reconstruct`.
    digest : str
        The subject's input hash (:func:`hairstudio.batch.subjects.input_hash`).
    photos : sequence of str, optional
        The subject's photos when it has no project yet: ``hairstudio new`` makes one in
        ``OUT/<name>/project/`` first (``cameras`` is then not read).

    Returns
    -------
    dict
        ``subject``, ``status`` (``done`` or ``failed``), ``seconds``, ``cpu_seconds`` (the
        worker process's CPU time, all its threads, while it ran), ``iou`` (mean mask IoU of
        the views, or None), ``error`` (one line, empty when done), ``worker`` (the process
        id that ran it).
    """
    from hairstudio.reconstruction import reconstruct

    started, cpu_started = time.perf_counter(), time.process_time()
    final = Path(out_root) / name
    partial = Path(out_root) / f".{name}.partial-{uuid.uuid4().hex[:8]}"
    row = {"subject": name, "status": "failed", "seconds": 0.0, "iou": None, "error": "",
           "worker": os.getpid()}
    try:
        if photos:
            from hairstudio.photos.project import new_project

            made, _ = new_project(list(photos), partial / PROJECT_FOLDER)
            report = reconstruct(made, partial, preset=preset, **options)
            # The project keeps its place in the finished folder: the report names it there.
            cameras = str(final.resolve() / PROJECT_FOLDER / made.name)
            report["cameras_file"] = cameras
            with atomic_write(partial / "report.json", "w") as handle:
                handle.write(json.dumps(report, indent=2) + "\n")
        else:
            report = reconstruct(cameras, partial, preset=preset, **options)
        stamp = {"input_hash": digest, "cameras": cameras, "preset": preset, "options": options,
                 "photos": list(photos)}
        (partial / STAMP_NAME).write_text(json.dumps(stamp, indent=2) + "\n", encoding="utf-8")
        replace_folder(partial, final)
        row.update(status="done", iou=mean_iou(report))
    except Exception as error:  # noqa: BLE001 - a subject's failure is recorded, the batch goes on
        row["error"] = one_line(error)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
        row["seconds"] = round(time.perf_counter() - started, 2)
        row["cpu_seconds"] = round(time.process_time() - cpu_started, 2)
    return row
