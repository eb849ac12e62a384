"""hair.usdc / hair.usda written with pxr and read back: the layout DCC tools need."""

import numpy as np
import pytest

from hairstudio.core.errors import InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.head.scalp_uv import scalp_uv
from hairstudio.io.usd_file import HairCurves, drop_short_strands, read_usd, write_usd
from hairstudio.usd_check import check_layout
from hairstudio.usd_export import tapered_widths


def make_curves(rng, n=40, guide=False):
    counts = rng.integers(2, 12, n)
    points = rng.normal(0, 0.05, (counts.sum(), 3)).astype(np.float32)
    strands = Strands(points, np.concatenate([[0], np.cumsum(counts)]))
    colours = rng.random((7, 3)).astype(np.float32)
    index = rng.integers(0, 7, strands.n_points)
    return HairCurves(strands, tapered_widths(strands), rng.random((n, 2)), np.arange(n) * 2,
                      colours, index, guide=guide)


@pytest.mark.parametrize("suffix", [".usdc", ".usda"])
def test_round_trip_keeps_points_counts_widths_and_primvars(tmp_path, suffix):
    rng = np.random.default_rng(1)
    curves, guides = make_curves(rng), make_curves(rng, 5, guide=True)
    scalp = TriangleMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]],
                         [[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    path = tmp_path / f"hair{suffix}"
    write_usd(path, curves, guides, {"head": TriangleMesh(scalp.vertices, scalp.faces), "scalp": scalp})
    assert not list(tmp_path.glob("*partial*"))
    hair = read_usd(path)
    back = hair.strands
    assert np.array_equal(back.strands.points, curves.strands.points)
    assert np.array_equal(back.strands.offsets, curves.strands.offsets)
    assert np.array_equal(back.widths, curves.widths) and hair.widths_interpolation == "vertex"
    assert np.array_equal(back.root_uv, curves.root_uv) and np.array_equal(back.strand_ids, curves.strand_ids)
    assert np.array_equal(back.colours, curves.vertex_colours()) and not back.guide
    assert hair.guides is not None and hair.guides.guide and len(hair.guides.strands) == 5
    assert (hair.up_axis, hair.meters_per_unit, hair.api_schemas) == ("Y", 1.0, ["GroomAPI"])
    assert (hair.curve_type, hair.wrap) == ("linear", "nonperiodic")
    assert np.all(hair.extent[0] <= curves.strands.points.min(axis=0))
    assert np.all(hair.extent[1] >= curves.strands.points.max(axis=0))
    assert set(hair.meshes) == {"head", "scalp"}
    assert np.array_equal(hair.meshes["scalp"].uv[hair.meshes["scalp"].uv_faces], scalp.uv[scalp.uv_faces])
    assert check_layout(hair) == []


def test_colours_as_an_indexed_list():
    from hairstudio.render import srgb_to_linear
    from hairstudio.usd_export import indexed_colours

    colors = np.array([[10, 20, 30], [200, 0, 5], [10, 20, 30], [0, 0, 0]], np.uint8)
    distinct, index = indexed_colours(colors)
    assert len(distinct) == 3 and index.dtype == np.int32
    assert np.allclose(distinct[index], srgb_to_linear(colors))


def test_widths_taper_root_to_tip_per_vertex():
    strands = Strands.from_list([np.zeros((3, 3)), np.zeros((2, 3))])
    assert np.allclose(tapered_widths(strands, 8e-5, 4e-5), [8e-5, 6e-5, 4e-5, 8e-5, 4e-5])


def test_short_strands_are_left_out_and_ids_kept():
    strands = Strands.from_list([np.zeros((3, 3)), np.zeros((1, 3)), np.ones((2, 3)), np.zeros((0, 3))])
    kept, index = drop_short_strands(strands)
    assert index.tolist() == [0, 2] and kept.counts.tolist() == [3, 2]
    assert np.array_equal(kept[1], np.ones((2, 3)))
    with pytest.raises(ValueError):
        HairCurves(strands, np.zeros(6), np.zeros((4, 2)), np.arange(4))
    with pytest.raises(ValueError, match="colour_index"):
        HairCurves(kept, np.zeros(5), np.zeros((2, 2)), np.arange(2), np.zeros((2, 3)), [0, 1, 2, 0, 0])


def test_scalp_uv_is_one_chart_crown_in_the_middle_face_up():
    centre = np.zeros(3)
    uv = scalp_uv([[0, 1, 0], [0, 0, 1], [0, 0, -1], [1, 0, 0]], centre)
    assert np.allclose(uv[0], [0.5, 0.5]) and np.allclose(uv[1], [0.5, 0.75])
    assert np.allclose(uv[2], [0.5, 0.25]) and np.allclose(uv[3], [0.75, 0.5])


def test_bad_names_and_files_are_one_line_input_errors(tmp_path):
    curves = make_curves(np.random.default_rng(2))
    with pytest.raises(InputError, match="not a USD file name"):
        write_usd(tmp_path / "hair.txt", curves)
    with pytest.raises(InputError, match="no such folder"):
        write_usd(tmp_path / "missing" / "hair.usdc", curves)
    (tmp_path / "bad.usdc").write_bytes(b"not usd at all")
    with pytest.raises(InputError, match="bad.usdc"):
        read_usd(tmp_path / "bad.usdc")
    with pytest.raises(InputError, match="no such file"):
        read_usd(tmp_path / "none.usdc")
