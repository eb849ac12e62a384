"""``photo_orientation``: the photos' doubled-angle Gabor maps, a view at a time."""

import numpy as np

from hairstudio.core.capture import Capture, View
from hairstudio.core.camera import Camera
from hairstudio.core.pipeline import drain
from hairstudio.stages.graph import GRAPH
from hairstudio.stages.orientation.photo_orientation import (PhotoOrientation,
                                                             PhotoOrientationParams,
                                                             view_orientations)
from generators import run_to_end


def striped_capture(size=96):
    """Two views of stripes: horizontal in front, at 45 degrees behind."""
    rows, cols = np.mgrid[:size, :size]
    views = []
    for name, phase in (("front", rows), ("back", rows + cols)):
        gray = (127 + 100 * np.sin(2 * np.pi * phase / 5.0)).astype(np.uint8)
        camera = Camera.standard(name, 500.0, (0.0, 0.0, 0.0), size, size)
        mask = np.zeros((size, size), bool)
        mask[16:80, 16:80] = True
        views.append(View(name, camera, np.repeat(gray[..., None], 3, axis=2), mask))
    return Capture(tuple(views))


def test_each_view_gets_its_doubled_angle_and_nothing_outside_the_mask():
    capture = striped_capture()
    masks = {view.name: view.hair_mask for view in capture.views}
    stage = PhotoOrientation()
    progress, views = run_to_end(stage.run({"capture": capture, "masks": masks},
                                           PhotoOrientationParams()))
    assert len(progress) == len(masks)  # a yield per view: a cancel waits for one at most
    for name, expected in (("front", 0.0), ("back", np.pi / 4)):
        cos2, sin2 = views[name]
        inner = masks[name].copy()
        inner[:24], inner[72:], inner[:, :24], inner[:, 72:] = False, False, False, False
        angle = 0.5 * np.arctan2(sin2[inner].mean(), cos2[inner].mean())
        difference = abs((angle - expected + np.pi / 2) % np.pi - np.pi / 2)
        assert difference < np.radians(5), (name, np.degrees(angle))
        assert not views[name][:, ~masks[name]].any()
    # The same maps as the function refine falls back on without the node.
    alone = view_orientations(capture, masks)
    for name in masks:
        np.testing.assert_array_equal(alone[name], views[name])
    assert stage.background and GRAPH["refine"][0].inputs[-1] == "photo_orientation"
    assert drain(stage.run({"capture": capture, "masks": masks}, PhotoOrientationParams())).keys() == masks.keys()
