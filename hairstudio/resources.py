"""The project's own data in ``resources/``: the bundled sample, and how it is made."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

RESOURCES = Path(__file__).resolve().parent.parent / "resources"

#: The bundled sample's hairstyle: shoulder-length, wavy, parted on the side.
SAMPLE_STYLE = dict(length=0.2, parting="side", volume=0.014, wave_amplitude=0.004,
                    wave_period=0.05, fringe=False)
SAMPLE_SEED = 7
SAMPLE_STRANDS = 6000
SAMPLE_SIZE = 800
SAMPLE_SCALE = 2000.0  # pixels per metre: the 800 px image spans 0.4 m
SAMPLE_CENTRE = (0.0, -0.03, 0.0)
HAIR_COLOUR = (92, 58, 34)
BACKGROUND = (205, 210, 214)


def sample_dir() -> Path:
    """The folder of the bundled sample (``cameras.json``, photos, masks, ``truth.data``)."""
    return RESOURCES / "sample"


def sample_cameras() -> Path:
    """The bundled sample's ``cameras.json``."""
    return sample_dir() / "cameras.json"


def make_sample(directory: Path, strand_count: int = SAMPLE_STRANDS, size: int = SAMPLE_SIZE,
                style=None, seed: int = SAMPLE_SEED, hair_color=HAIR_COLOUR, body: bool = True,
                span: float | None = None, centre=SAMPLE_CENTRE) -> None:
    """Build a four-view case: a procedural hairstyle rendered by the project's renderer.

    Writes ``front.png`` etc., ``*_mask.png``, ``cameras.json``, the ground-truth strands
    ``truth.data`` and the style ``style.json``. Deterministic. The defaults make the
    bundled sample; ``style`` (a HairStyle), ``seed`` and ``hair_color`` (sRGB 0-255) make
    other cases. ``body`` (default) grows the hair against the reference bust (it rests on
    the shoulders) and draws the bust in the photos (the masks lose what it hides), as real
    photos are; ``body=False`` the head alone. ``span`` (metres the image's height covers;
    default 0.4) and ``centre`` ((3,) metres, the image's centre) frame longer hair.
    """
    from hairstudio.core.camera import Camera, STANDARD_VIEWS
    from hairstudio.database.procedural import HairStyle, grow_style
    from hairstudio.eval.masks import STRAND_WIDTH_PX, visible_hair_mask
    from hairstudio.head import HeadModel
    from hairstudio.io.cameras_file import camera_entry, write_cameras
    from hairstudio.io.images import write_png
    from hairstudio.io.strand_formats import write_data
    from hairstudio.render import render_strands_shaded

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    head = HeadModel.reference(body=body)
    style = HairStyle(**SAMPLE_STYLE) if style is None else style
    strands = grow_style(head, style, strand_count, seed=seed)
    scale = SAMPLE_SCALE * size / SAMPLE_SIZE
    if span is not None:
        scale = size / float(span)
    entries = []
    for name in STANDARD_VIEWS:
        camera = Camera.standard(name, scale, centre, size, size)
        photo = render_strands_shaded(strands, camera, head_mesh=head.occluder, background=BACKGROUND,
                                      hair_color=hair_color, width_px=STRAND_WIDTH_PX,
                                      seed=seed)
        write_png(directory / f"{name}.png", photo)
        write_png(directory / f"{name}_mask.png", visible_hair_mask(strands, camera, head.occluder))
        entries.append(camera_entry(camera, f"{name}.png", f"{name}_mask.png"))
    write_cameras(directory / "cameras.json", entries)
    write_data(directory / "truth.data", strands)
    record = {"style": dataclasses.asdict(style), "seed": seed, "strands": strand_count}
    record["body"] = bool(body)
    (directory / "style.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
