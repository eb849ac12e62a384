"""``hairstudio bench``'s ``new`` line: a project from four 12-megapixel photos, timed."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import cv2
import numpy as np

from hairstudio.photos.views import VIEW_NAMES

#: The benchmark's photo size: 4000 x 3000 pixels, 12 megapixels (a phone's).
PHOTO_SIZE = (4000, 3000)


def make_large_photos(folder: Path, size=PHOTO_SIZE, quality: int = 92) -> list[Path]:
    """The bundled sample's four photos enlarged to ``size`` (landscape), as JPEGs.

    Each photo is scaled up to the height and laid in the middle of a frame of its own
    background colour; the names say nothing of the views (``photo0.jpg`` ...), so the
    views are guessed from the photos.
    """
    from hairstudio.resources import sample_dir

    folder.mkdir(parents=True, exist_ok=True)
    width, height = size
    paths = []
    for index, view in enumerate(VIEW_NAMES):
        photo = cv2.imread(str(sample_dir() / f"{view}.png"))
        large = cv2.resize(photo, (height, height), interpolation=cv2.INTER_CUBIC)
        frame = np.empty((height, width, 3), np.uint8)
        frame[:] = photo[0, 0]
        left = (width - height) // 2
        frame[:, left:left + height] = large
        path = folder / f"photo{index}.jpg"
        cv2.imwrite(str(path), frame, [cv2.IMWRITE_JPEG_QUALITY, quality])
        paths.append(path)
    return paths


def bench_new_project(out_dir: Path) -> dict:
    """Time ``hairstudio new`` on four 12-megapixel photos.

    Returns
    -------
    dict
        ``seconds`` (the whole command: reading, guessing, writing), ``views`` (the
        guessed view of each photo, in order), ``megapixels``.
    """
    from hairstudio.photos.project import new_project

    out_dir = Path(out_dir)
    photos = make_large_photos(out_dir / "photos")
    project = out_dir / "project"
    shutil.rmtree(project, ignore_errors=True)
    started = time.perf_counter()
    _, guesses = new_project(photos, project)
    seconds = time.perf_counter() - started
    return {"seconds": seconds, "views": [g.view for g in guesses],
            "megapixels": PHOTO_SIZE[0] * PHOTO_SIZE[1] / 1e6}
