"""The experiments' pictures: image grids of results beside the truth, and plots of numbers."""

from __future__ import annotations

import cv2
import numpy as np

from hairstudio.eval.evaluate import view_cameras
from hairstudio.render import render_strands_shaded
from hairstudio.resources import HAIR_COLOUR

#: Pixels of a grid cell.
CELL = 200
LABEL_WIDTH = 170
BACKGROUND = (255, 255, 255)


def grid_cameras(capture, size: int = CELL) -> dict:
    """The capture's views and the four 45-degree diagonals, as ``size`` pixel cameras."""
    cameras = {}
    for name, (_, camera) in view_cameras(capture).items():
        factor = size / camera.width
        P = camera.P * factor
        P[:, 3] += 0.5 * factor - 0.5
        cameras[name] = type(camera)(name, P, camera.direction, size, round(camera.height * factor))
    return cameras


def _text(image: np.ndarray, lines, origin=(6, 18), scale: float = 0.45) -> np.ndarray:
    x, y = origin
    for line in lines:
        cv2.putText(image, line, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (20, 20, 20), 1,
                    cv2.LINE_AA)
        y += int(32 * scale + 6)
    return image


def wrapped(label: str, width: int = 22) -> list:
    """``label`` in lines of at most ``width`` characters (broken at spaces)."""
    import textwrap

    return textwrap.wrap(label, width) or [""]


def strands_row(strands, cameras: dict, head, label, colors=None) -> np.ndarray:
    """One grid row: a label cell, then the strands rendered from each camera."""
    cells = []
    for camera in cameras.values():
        cells.append(render_strands_shaded(strands, camera, head_mesh=head.occluder,
                                           hair_color=HAIR_COLOUR, vertex_colors=colors,
                                           width_px=1.0))
    height = max(cell.shape[0] for cell in cells)
    label_cell = np.full((height, LABEL_WIDTH, 3), BACKGROUND, np.uint8)
    _text(label_cell, label if isinstance(label, (list, tuple)) else wrapped(label))
    return np.hstack([label_cell, *cells])


def header_row(cameras: dict, kinds: dict) -> np.ndarray:
    """View names over the grid's columns (held-out views marked)."""
    header = np.full((26, LABEL_WIDTH + CELL * len(cameras), 3), BACKGROUND, np.uint8)
    for index, name in enumerate(cameras):
        text = name if kinds.get(name) == "input" else f"{name} (held out)"
        _text(header, [text], origin=(LABEL_WIDTH + index * CELL + 6, 18), scale=0.42)
    return header


def grid(rows: list, cameras: dict, kinds: dict) -> np.ndarray:
    """The header and ``rows`` (from :func:`strands_row`) stacked, a thin gap between."""
    width = max(row.shape[1] for row in rows)
    parts = [header_row(cameras, kinds)]
    for row in rows:
        if row.shape[1] < width:
            row = np.hstack([row, np.full((row.shape[0], width - row.shape[1], 3), BACKGROUND,
                                          np.uint8)])
        parts += [row, np.full((3, width, 3), BACKGROUND, np.uint8)]
    return np.vstack(parts)


def plot(path, series: dict, xlabel: str, ylabels: dict, title: str, x_ticks=None,
         kind: str = "line") -> None:
    """A plot of the numbers, one panel per y quantity, written as PNG.

    Parameters
    ----------
    path : str or os.PathLike
    series : dict of str to dict of str to (x, mean, spread)
        Per line (a setting), per quantity: the x values and the means and spreads (or
        None) at them.
    xlabel : str
    ylabels : dict of str to str
        Quantity -> axis label, one panel each.
    title : str
    x_ticks : list of str, optional
        Tick labels for bar charts (``kind="bar"``: x are category indices).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # The legend goes below the panels, where it covers no bar or point.
    columns = len(series) if sum(len(label) for label in series) <= 80 else 2
    legend_height = 0.1 + 0.2 * -(-len(series) // max(1, columns))
    figure, axes = plt.subplots(1, len(ylabels), figsize=(4.2 * len(ylabels), 3.4 + legend_height),
                                squeeze=False)
    for axis, (quantity, ylabel) in zip(axes[0], ylabels.items()):
        means = []
        for line_index, (label, quantities) in enumerate(series.items()):
            if quantity not in quantities:
                continue
            x, mean, spread = quantities[quantity]
            x, mean = np.asarray(x, float), np.asarray(mean, float)
            means.append(mean)
            if kind == "bar":
                width = 0.8 / max(1, len(series))
                axis.bar(x + (line_index - (len(series) - 1) / 2) * width, mean, width, label=label,
                         yerr=spread)
            else:
                axis.errorbar(x, mean, yerr=spread, marker="o", capsize=3, label=label)
        if kind == "bar" and means:
            # Bars of 0.88 and 0.90 look the same from zero: start the axis near the lowest.
            values = np.concatenate(means)
            values = values[np.isfinite(values)]
            if values.size:
                low, high = float(values.min()), float(values.max())
                axis.set_ylim(bottom=max(0.0, low - 0.5 * (high - low) - 0.01 * abs(high)))
        axis.set_xlabel(xlabel)
        axis.set_ylabel(ylabel)
        axis.grid(alpha=0.3)
        if x_ticks is not None:
            axis.set_xticks(range(len(x_ticks)), x_ticks, rotation=20)
    handles, labels = axes[0][0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=max(1, columns),
                  fontsize=8, frameon=False)
    figure.suptitle(title)
    figure.tight_layout(rect=(0, legend_height / figure.get_figheight(), 1, 1))
    figure.savefig(path, dpi=110)
    plt.close(figure)
