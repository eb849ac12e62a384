"""Strands hanging from the back of the reference scalp, four views of them, and their
drawn orientation maps: the photos' orientation, made from known strands (for the tests of
``refine``'s photo curls and photo alignment)."""

import numpy as np

from hairstudio.core.camera import Camera
from hairstudio.core.strands import Strands
from hairstudio.render import render_orientation_map

SIZE = 240
STEP = 0.004


def back_strands(head) -> Strands:
    """About 120 strands, 16 cm, falling from the back and sides of the scalp 1 cm apart."""
    vertices = head.scalp.vertices.astype(np.float64)
    centre = vertices.mean(axis=0)
    rng = np.random.default_rng(1)
    roots = []
    for index in rng.permutation(len(vertices)):
        p = vertices[index]
        if p[2] > centre[2] - 0.02 or p[1] > vertices[:, 1].max() - 0.03:
            continue  # the face side and the crown
        if all(np.linalg.norm(p - q) > 0.012 for q in roots):
            roots.append(p)
        if len(roots) == 120:
            break
    roots = np.array(roots)
    out = roots - centre
    out[:, 1] = 0.0
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    steps = np.arange(40)[None, :, None] * STEP
    down = np.array([0.0, -1.0, 0.0])
    points = roots[:, None] + 0.004 * out[:, None] + steps * (0.93 * down + 0.37 * out[:, None])
    offsets = np.arange(len(roots) + 1) * points.shape[1]
    return Strands(points.reshape(-1, 3).astype(np.float32), offsets)


def cameras_for(head):
    lower, upper = head.mesh.bounds()
    centre = (lower + upper) / 2.0 + np.array([0.0, -0.05, 0.0])
    return {name: Camera.standard(name, SIZE / 0.36, centre, SIZE, SIZE)
            for name in ("front", "back", "left", "right")}


def orientation_maps(strands, cameras):
    """Per view confidence times (cos, sin) of twice the drawn strands' angle."""
    maps = {}
    for name, camera in cameras.items():
        angle, covered = render_orientation_map(strands, camera, 1.5)
        weight = covered.astype(np.float32)
        maps[name] = np.stack([weight * np.cos(2 * angle), weight * np.sin(2 * angle)])
    return maps


def agreement(strands, truth_maps, cameras) -> float:
    """Mean cos(2 x angle difference) of the strands' drawn orientation with the truth's."""
    total, count = 0.0, 0
    for name, camera in cameras.items():
        angle, covered = render_orientation_map(strands, camera, 1.5)
        cx, sy = truth_maps[name]
        both = covered & (np.hypot(cx, sy) > 0)
        total += float((cx * np.cos(2 * angle) + sy * np.sin(2 * angle))[both].sum())
        count += int(both.sum())
    return total / max(count, 1)
