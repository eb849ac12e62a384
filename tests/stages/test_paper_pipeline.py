"""The paper's strand nodes in the whole pipeline: the shared preview reconstruction keeps
every strand inside every input mask and says so in report.json; ``--strands-method simple``
is the foundation's path unchanged; ``--no-refine`` passes the grown hair through.
"""

import json

import numpy as np
import pytest

from hairstudio.cli import main
from hairstudio.core.pipeline import Pipeline, ResultCache, drain
from hairstudio.head import HeadModel
from hairstudio.io.cameras_file import read_cameras
from hairstudio.io.strand_formats import read_data
from hairstudio.reconstruction import load_inputs
from hairstudio.resources import sample_dir
from hairstudio.stages.graph import build_pipeline, strands_method_overrides
from hairstudio.stages.strands.grow import grow_strands
from hairstudio.stages.strands.mask_constraint import MaskTest
from hairstudio.stages.strands.refine import smooth_strands


def test_every_strand_stays_inside_every_input_mask(preview_run):
    report = json.loads((preview_run / "report.json").read_text())
    counts = report["mask_constraint"]
    assert counts["points_outside_after"] == 0
    assert counts["points_bent"] + counts["points_cut"] >= counts["points_outside"] > 0
    assert report["options"]["strands_method"] == "paper"
    # preview's 1,000 guides: 60 % from the scalp, the rest coverage guides where hair is
    # left empty (the budget is seldom all used)
    assert 600 < report["guides"] <= 1000 and report["refine_detail"]["segments"] > 0
    assert {"guides", "constrain"} <= set(report["stages"])

    capture = read_cameras(sample_dir() / "cameras.json")
    masks = {view.name: view.hair_mask for view in capture.views}
    cameras = {view.name: view.camera for view in capture.views}
    strands = read_data(preview_run / "hair.data")
    points = strands.points.astype(np.float64)
    after_root = np.ones(len(points), dtype=bool)
    after_root[strands.offsets[:-1]] = False
    allowed = MaskTest(masks, cameras, HeadModel.reference()).allowed_by_all(points)
    assert allowed[after_root].all()


@pytest.fixture(scope="module")
def small_pipeline(small_sample):
    """The small sample's pipeline at preview (visual hull, 400 strands), by strands method.

    One pipeline (one result cache) for every build: the nodes before the strands are
    computed once for the module, as the window's session does when a parameter changes.
    """
    capture, head = load_inputs(small_sample / "cameras.json")
    shared = Pipeline(ResultCache(64))

    def build(method, **changes):
        overrides = strands_method_overrides(method)
        overrides["retrieve"] = {"method": "visual-hull"}
        overrides["synthesize"] = {"method": "blend"}
        overrides["grow"]["strand_count"] = 400
        overrides["guides"]["count"] = 200
        for node, values in changes.items():
            overrides[node].update(values)
        return build_pipeline(capture, head, "preview", overrides, pipeline=shared)

    return build, head


def test_simple_method_is_the_foundations_path(small_pipeline):
    build, head = small_pipeline
    pipeline = build("simple")
    results = pipeline.compute()
    assert results["guides"] is None and results["field"].normal is None
    # The mask constraint only counts; refine smooths exactly what grow traced.
    final = results["constrain"]
    assert final.strands is results["refine"] and final.counts["points_bent"] == 0
    grow = pipeline.nodes["grow"].params
    refine = pipeline.nodes["refine"].params
    again = drain(grow_strands(results["field"], head, grow))
    expected = smooth_strands(again, refine.smoothing_passes, head, refine.head_margin)
    assert np.array_equal(final.strands.points, expected.points)
    assert np.array_equal(final.strands.offsets, expected.offsets)


def test_paper_method_and_no_refine(small_pipeline):
    build, head = small_pipeline
    results = build("paper").compute()
    hair = results["refine"]
    assert len(results["constrain"].strands) == 400
    assert len(hair.guides) <= 200 and results["field"].normal is not None
    unrefined = build("paper", refine={"enabled": False}).compute()
    assert unrefined["refine"] is unrefined["grow"]
    # The cache: only refine and what follows it ran again; grow's result is the same one.
    assert np.array_equal(unrefined["grow"].strands.points, results["grow"].strands.points)


def test_strands_method_on_the_command_line(small_sample, tmp_path):
    args = ["reconstruct", str(small_sample / "cameras.json"), "--preset", "preview",
            "--strands", "300", "--shape", "visual-hull", "--texture", "blend", "--quiet"]
    assert main(args + ["-o", str(tmp_path / "simple"), "--strands-method", "simple"]) == 0
    assert main(args + ["-o", str(tmp_path / "paper"), "--no-refine"]) == 0
    simple = json.loads((tmp_path / "simple" / "report.json").read_text())
    paper = json.loads((tmp_path / "paper" / "report.json").read_text())
    assert simple["options"]["strands_method"] == "simple" and simple["guides"] == 0
    assert simple["mask_constraint"]["points_bent"] == 0
    assert paper["options"]["refine"] is False and paper["refine_detail"] is None
    assert paper["strands"] == simple["strands"] == 300
    assert len(read_data(tmp_path / "paper" / "hair.data")) == 300


def test_one_or_two_photos_root_the_coverage_guides_that_leave_the_hair_short():
    import dataclasses

    from hairstudio.stages.graph import FEW_VIEWS_ROOT_REACH

    capture, head = load_inputs(sample_dir() / "cameras.json")
    reach = {}
    for count in (1, 2, 3, 4):
        fewer = dataclasses.replace(capture, views=tuple(capture.views[:count]))
        reach[count] = build_pipeline(fewer, head, "preview").nodes["guides"].params.coverage_root_reach
    assert reach == {1: FEW_VIEWS_ROOT_REACH, 2: FEW_VIEWS_ROOT_REACH, 3: 0.0, 4: 0.0}
    one = dataclasses.replace(capture, views=capture.views[:1])
    overridden = build_pipeline(one, head, "preview", {"guides": {"coverage_root_reach": 0.01}})
    assert overridden.nodes["guides"].params.coverage_root_reach == 0.01     # the user's wins
    # The window's preset change keeps the rule (gui.session.Session.preset_change).
    from hairstudio.stages.graph import capture_params

    assert capture_params("full", one)["guides"].coverage_root_reach == FEW_VIEWS_ROOT_REACH
    assert capture_params("full", capture)["guides"].coverage_root_reach == 0.0
