"""Direction strokes where the growth prior fails: hair combed up to the crown (an updo).

The automatic prior says hair runs away from the crown near the scalp, so on an updo it
points every strand the wrong way: undirected F1 is high, directed F1 low. A few strokes
drawn along real strands (root to tip, as a user draws them) turn the labelling round.
"""

import numpy as np
import pytest

from hairstudio.database.procedural import HairStyle
from hairstudio.eval.strand_metrics import strand_scores
from hairstudio.io.strand_formats import read_data
from hairstudio.reconstruction import load_database, load_inputs, run_pipeline
from hairstudio.resources import make_sample
from hairstudio.stages.graph import build_pipeline

UPDO = HairStyle(length=0.13, parting="none", comb_up=1.0, gravity=0.0, volume=0.008)


def strokes_along_truth(truth, camera, view: str, count: int, spacing: float = 0.03,
                        vertices: int = 14) -> tuple:
    """``count`` direction strokes in ``view``: the first vertices of the truth strands
    rooted most toward the camera (and low), no two roots within ``spacing`` metres."""
    roots = truth.points[truth.offsets[:-1]].astype(np.float64)
    chosen, strokes = [], []
    for s in np.argsort(roots @ camera.direction + 0.5 * roots[:, 1]):
        if any(np.linalg.norm(roots[s] - roots[c]) < spacing for c in chosen):
            continue
        chosen.append(s)
        points = truth.points[truth.offsets[s]:truth.offsets[s + 1]][:vertices]
        strokes.append((view, tuple((float(u), float(v))
                                    for u, v in camera.project(points.astype(np.float64)))))
        if len(chosen) == count:
            break
    return tuple(strokes)


@pytest.fixture(scope="module")
def updo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("updo")
    make_sample(folder, strand_count=1500, size=320, style=UPDO, seed=5)
    return folder


def test_strokes_raise_directed_f1_where_the_prior_fails(updo):
    capture, head = load_inputs(updo / "cameras.json")
    truth = read_data(updo / "truth.data")
    strokes = sum((strokes_along_truth(truth, capture.view(name).camera, name, 2)
                   for name in ("front", "back", "left", "right")), ())
    assert len(strokes) == 8
    database = load_database("database")
    scores, pipeline = {}, None
    for label, given in (("prior", ()), ("strokes", strokes)):
        pipeline = build_pipeline(capture, head, "preview", {"orient": {"strokes": given}},
                                  pipeline=pipeline, database=database)
        reconstruction = run_pipeline(pipeline)
        scores[label] = strand_scores(reconstruction.strands, truth, seed=0)["thresholds"][3]
        if given:
            assert reconstruction.results["orient"].stats["constrained_clusters"] > 0
    prior, stroked = scores["prior"], scores["strokes"]
    # The shape is found either way; only the root-to-tip sense differs.
    assert prior["f1"] > 0.85 and stroked["f1"] > 0.85
    assert prior["directed_f1"] < 0.5
    assert stroked["directed_f1"] > prior["directed_f1"] + 0.3
