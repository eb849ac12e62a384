"""``hairstudio render RESULT_DIR [--turntable] -o FILE``: pictures of a finished result.

Reads the result's strands (``hair.data``) and their colours (``hair.ply``'s vertex colours,
when it has them), renders them over the reference head, and writes a PNG of the four views
or a turntable (36 frames around the head) as an animated GIF or an MP4.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from hairstudio.core.errors import InputError
from hairstudio.head import HeadModel
from hairstudio.io.images import write_png
from hairstudio.io.strand_formats import read_data, read_ply_colors
from hairstudio.render.turntable import FRAME_SIZE, render_frames, turntable_cameras

#: Picture formats by suffix.
STILL_SUFFIXES = (".png",)
MOVIE_SUFFIXES = (".gif", ".mp4")
#: Frames per second of a turntable.
FPS = 12


def load_result(result_dir):
    """The strands of a result folder and their vertex colours (or None)."""
    folder = Path(result_dir)
    if not folder.is_dir():
        raise InputError(folder, "not a folder (expected a result of hairstudio reconstruct)")
    data = folder / "hair.data"
    if not data.is_file():
        raise InputError(data, "missing: the folder holds no hairstudio result")
    strands = read_data(data)
    colors = None
    if (folder / "hair.ply").is_file():
        colors = read_ply_colors(folder / "hair.ply")
        if colors is not None and len(colors) != strands.n_points:
            colors = None  # a PLY of other strands: draw in the default colour
    return strands, colors


def write_movie(path: Path, frames: list) -> None:
    """Frames ((H, W, 3) uint8 RGB) as an animated GIF or MP4, atomically."""
    partial = path.with_name(path.stem + ".partial" + path.suffix)
    try:
        if path.suffix == ".gif":
            from PIL import Image

            images = [Image.fromarray(frame) for frame in frames]
            images[0].save(partial, save_all=True, append_images=images[1:], loop=0,
                           duration=round(1000 / FPS), optimize=False)
        else:
            height, width = frames[0].shape[:2]
            writer = cv2.VideoWriter(str(partial), cv2.VideoWriter_fourcc(*"mp4v"), FPS,
                                     (width, height))
            if not writer.isOpened():
                raise InputError(path, "this OpenCV cannot write MP4 here; use .gif")
            for frame in frames:
                writer.write(np.ascontiguousarray(frame[..., ::-1]))
            writer.release()
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def write_turntable(out, strands, colors=None, head_mesh=None, frames: int = 36,
                    size: int = FRAME_SIZE, progress=None, frame_mesh=None) -> Path:
    """``frames`` shaded views around the head as an animated GIF or MP4 (by ``out``'s suffix).

    Parameters
    ----------
    out : str or os.PathLike
        ``.gif`` or ``.mp4``.
    strands : Strands
    colors : (M, 3) uint8 sRGB, optional
        The strands' vertex colours.
    head_mesh : TriangleMesh, optional
        Drawn with the strands (the head, or the head and its body).
    frames, size : int
        Frames, and pixels of each (square) frame.
    progress : callable, optional
        ``progress(done, total)`` after each frame.
    frame_mesh : TriangleMesh, optional
        What the frames are fitted to with the strands (default ``head_mesh``): the head
        alone keeps a body from shrinking the hair in the picture.

    Raises
    ------
    InputError
        A suffix that does not fit, an MP4 this OpenCV cannot write.
    """
    out = Path(out)
    if out.suffix.lower() not in MOVIE_SUFFIXES:
        raise InputError(out, f"expected a file ending in {' or '.join(MOVIE_SUFFIXES)}")
    cameras = turntable_cameras(strands, head_mesh if frame_mesh is None else frame_mesh, frames, size)
    write_movie(out, render_frames(strands, cameras, head_mesh, colors, progress))
    return out


def render_result(result_dir, out, turntable: bool = False, frames: int = 36,
                  size: int = FRAME_SIZE, progress=None) -> Path:
    """Write pictures of the result in ``result_dir`` to ``out``; returns the path written.

    Parameters
    ----------
    result_dir : str or os.PathLike
        A folder written by ``hairstudio reconstruct``.
    out : str or os.PathLike
        ``.png`` (the four views side by side) or, with ``turntable``, ``.gif`` / ``.mp4``.
    turntable : bool
        ``frames`` views around the head instead of four.
    size : int
        Pixels of each (square) view.
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Raises
    ------
    InputError
        A folder without a result, a suffix that does not fit, an unwritable ``out``.
    """
    out = Path(out)
    suffixes = MOVIE_SUFFIXES if turntable else STILL_SUFFIXES
    if out.suffix.lower() not in suffixes:
        raise InputError(out, f"expected a file ending in {' or '.join(suffixes)}"
                              + ("" if turntable else " (a turntable: --turntable)"))
    if frames < 1 or size < 16:
        raise InputError(None, "--frames must be at least 1 and --size at least 16")
    if not out.parent.is_dir():
        raise InputError(out, "its folder does not exist")
    strands, colors = load_result(result_dir)
    head = HeadModel.reference()
    try:
        if not turntable:
            # Framed on the hair and the head; the body is drawn where it falls.
            cameras = turntable_cameras(strands, head.mesh, frames=4, size=size)
            write_png(out, np.hstack(render_frames(strands, cameras, head.occluder, colors)))
        else:
            write_turntable(out, strands, colors, head.occluder, frames, size, progress,
                            frame_mesh=head.mesh)
    except OSError as error:
        raise InputError(out, f"cannot write the picture ({error.strerror or error})") from error
    return out
