"""Inconsistent masks (paper Fig. 9): long hair in the front photo, short in the back one."""

import dataclasses

import numpy as np

from hairstudio.eval.consistency import CONSISTENT_IOU, mask_consistency


def test_masks_of_long_hair_in_front_and_short_in_the_back_are_named(small_sample):
    from hairstudio.database.store import HairDatabase
    from hairstudio.head import HeadModel
    from hairstudio.io.cameras_file import read_cameras
    from hairstudio.stages.graph import build_pipeline

    capture = read_cameras(small_sample / "cameras.json")
    back = capture.view("back")
    rows = np.nonzero(back.hair_mask.any(axis=1))[0]
    short = back.hair_mask.copy()
    short[rows.min() + (rows.max() - rows.min()) // 3:] = False  # the back's hair ends high
    views = tuple(dataclasses.replace(v, hair_mask=short) if v.name == "back" else v
                  for v in capture.views)
    capture = dataclasses.replace(capture, views=views)
    head = HeadModel.reference()
    pipeline = build_pipeline(capture, head, "preview", database=HairDatabase.load(progress=False))
    for _ in pipeline.run("deform"):
        pass
    results = {n: pipeline.cache.get(pipeline.keys()[n]) for n in ("segment", "cameras", "deform")}
    consistency = mask_consistency(results["deform"], results["segment"], results["cameras"], head.mesh)
    assert not consistency["consistent"], consistency
    assert consistency["worst_view"] in ("back", "front")
    assert consistency["iou_deformed"][consistency["worst_view"]] < CONSISTENT_IOU
    assert "cannot come from one 3D shape" in consistency["message"]
    print("inconsistent masks:", consistency["iou_deformed"], consistency["message"])
