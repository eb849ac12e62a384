"""The user-stroke file, ``strokes.json`` (DESIGN.md, "User strokes"), beside ``cameras.json``.

``{"format": "hairstudio-strokes", "version": 1, "views": {"front": {"hair": [...],
"not_hair": [...], "direction": [...]}}}``: per view, lists of polylines, each a list of
``[u, v]`` pixel coordinates in that view's image. ``hair`` / ``not_hair`` edit the
segmentation; ``direction`` strokes run from root to tip and fix the hair's growth
direction where they pass. The GUI writes this file; the command line reads it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from hairstudio.core.errors import InputError, check_keys, warn_input
from hairstudio.io.atomic import atomic_write

FORMAT = "hairstudio-strokes"
VERSION = 1
FILE_NAME = "strokes.json"
KINDS = ("hair", "not_hair", "direction")
#: Points a stroke of each kind needs at least (a direction needs a start and an end).
MIN_POINTS = {"hair": 1, "not_hair": 1, "direction": 2}
#: The keys of the file's top level; any other is refused (a misspelt ``views`` would
#: otherwise read as "no strokes").
TOP_KEYS = ("format", "version", "views")


@dataclass(frozen=True)
class Strokes:
    """The user's strokes by view and kind.

    Attributes
    ----------
    views : dict of str to dict of str to tuple of polylines
        ``views[view][kind]`` is a tuple of polylines, each a tuple of ``(u, v)`` float
        pixel coordinates; ``kind`` is one of :data:`KINDS`.
    """

    views: dict = field(default_factory=dict)

    def of_kind(self, kind: str) -> tuple:
        """``((view, polyline), ...)`` of one kind, views in file order."""
        return tuple((view, line) for view, kinds in self.views.items()
                     for line in kinds.get(kind, ()))

    def direction_strokes(self) -> tuple:
        """The direction strokes as ``OrientParams.strokes``: ``((view, ((u, v), ...)), ...)``."""
        return self.of_kind("direction")

    def segment_strokes(self) -> tuple:
        """The hair / not-hair strokes as ``SegmentParams.strokes``: ``((view, kind, points), ...)``."""
        return tuple((view, kind, line) for view, kinds in self.views.items()
                     for kind in ("hair", "not_hair") for line in kinds.get(kind, ()))


def _polyline(value, path, where: str, min_points: int) -> tuple:
    if not isinstance(value, list) or len(value) < min_points:
        raise InputError(path, f"{where}: expected a list of at least {min_points} [u, v] points")
    points = []
    for k, point in enumerate(value):
        try:
            valid = (isinstance(point, list) and len(point) == 2
                     and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in point)
                     and all(math.isfinite(float(x)) for x in point))
        except OverflowError:  # an integer too large for a float
            valid = False
        if not valid:
            raise InputError(path, f"{where}[{k}]: expected [u, v], two finite numbers (pixels)")
        points.append((float(point[0]), float(point[1])))
    return tuple(points)


def _clipped(line: tuple, size) -> tuple:
    """``line``'s points moved into the image of ``size`` (width, height), pixel centres."""
    width, height = size
    return tuple((min(max(u, 0.0), width - 1.0), min(max(v, 0.0), height - 1.0)) for u, v in line)


def parse_strokes(document, path=None, view_names=None, sizes=None) -> Strokes:
    """Validate a parsed ``strokes.json`` document.

    Parameters
    ----------
    document : object
        What ``json.load`` returned.
    path : str or os.PathLike, optional
        Named in error messages.
    view_names : iterable of str, optional
        The capture's views; a stroke in another view is an error.
    sizes : dict of str to (int, int), optional
        Each view's image (width, height): points outside it are moved onto its border,
        with an :class:`~hairstudio.core.errors.InputWarning` naming the file.

    Raises
    ------
    InputError
        One line naming the file and the problem, e.g.
        ``views.front.direction[0]: expected a list of at least 2 [u, v] points``.
    """
    if not isinstance(document, dict):
        raise InputError(path, "expected a JSON object")
    if document.get("format") != FORMAT:
        raise InputError(path, f"format: expected {FORMAT!r} (got {document.get('format')!r})")
    if document.get("version") != VERSION:
        raise InputError(path, f"version: expected {VERSION} (got {document.get('version')!r})")
    check_keys(document, TOP_KEYS, path)
    if "views" not in document:
        raise InputError(path, "views: missing (an object of view name to strokes; {} for none)")
    views = document["views"]
    if not isinstance(views, dict):
        raise InputError(path, "views: expected an object of view name to strokes")
    known = None if view_names is None else list(view_names)
    result = {}
    for view, kinds in views.items():
        if known is not None and view not in known:
            raise InputError(path, f"views.{view}: no such view in the capture "
                                   f"({', '.join(known)})")
        if not isinstance(kinds, dict):
            raise InputError(path, f"views.{view}: expected an object with "
                                   f"{', '.join(KINDS)} lists")
        parsed = {}
        for kind, lines in kinds.items():
            if kind not in KINDS:
                raise InputError(path, f"views.{view}.{kind}: unknown stroke kind "
                                       f"(expected {', '.join(KINDS)})")
            if not isinstance(lines, list):
                raise InputError(path, f"views.{view}.{kind}: expected a list of polylines")
            parsed[kind] = tuple(_polyline(line, path, f"views.{view}.{kind}[{k}]",
                                           MIN_POINTS[kind]) for k, line in enumerate(lines))
            if sizes is not None and view in sizes:
                clipped = tuple(_clipped(line, sizes[view]) for line in parsed[kind])
                outside = sum(a != b for a, b in zip(clipped, parsed[kind]))
                if outside:
                    width, height = sizes[view]
                    warn_input(path, f"views.{view}.{kind}: {outside} stroke(s) run outside the "
                                     f"{width}x{height} image; clipped to its border")
                parsed[kind] = clipped
        result[view] = parsed
    return Strokes(result)


def read_strokes(path, view_names=None, sizes=None) -> Strokes:
    """Read and validate a ``strokes.json`` (see :func:`parse_strokes`).

    Raises
    ------
    InputError
        An unreadable file, invalid JSON or a wrong field, in one line naming the file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise InputError(path, f"cannot read the stroke file ({error.strerror or error})") from error
    except UnicodeDecodeError as error:
        raise InputError(path, "the stroke file is not UTF-8 text") from error
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(path, f"not valid JSON (line {error.lineno}, column {error.colno}: "
                               f"{error.msg})") from error
    except RecursionError:
        raise InputError(path, "not valid JSON (nested too deeply)") from None
    return parse_strokes(document, path, view_names, sizes)


def strokes_document(strokes: Strokes) -> dict:
    """The JSON document of ``strokes``."""
    return {"format": FORMAT, "version": VERSION,
            "views": {view: {kind: [[list(point) for point in line] for line in lines]
                             for kind, lines in kinds.items()}
                      for view, kinds in strokes.views.items()}}


def write_strokes(path, strokes: Strokes) -> None:
    """Write ``strokes`` as ``strokes.json`` (atomically)."""
    with atomic_write(path, "w") as handle:
        handle.write(json.dumps(strokes_document(strokes), indent=1) + "\n")
