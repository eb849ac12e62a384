"""Software rendering, no OpenGL: masks, depth, face ids and shading of meshes; masks, depth,
orientation maps and shaded previews of strands; UV rasterization.

Hot loops are numba kernels (:mod:`hairstudio.render.raster`); triangles use a crack-free,
winding-independent coverage rule, strands are drawn as capsules of a given pixel width.
Colours are sRGB triples of 0-255 values. :mod:`hairstudio.render.hair_view` holds the
same hair model for the window's OpenGL view (per-vertex inputs and GLSL; no GL calls).
"""

from hairstudio.render.mesh_render import (
    MeshRaster,
    composite_mesh_shaded,
    default_light,
    dilate_texture,
    rasterize_mesh,
    rasterize_uv,
    render_mesh_depth,
    render_mesh_face_ids,
    render_mesh_mask,
    render_mesh_shaded,
    render_mesh_textured,
    shade_mesh_linear,
    srgb_to_linear,
    texel_normals,
    texel_positions,
    voxelize_mesh,
)
from hairstudio.render.strand_render import (
    StrandRaster,
    fill_small_holes,
    hair_mask_from_strands,
    rasterize_strands,
    render_orientation_map,
    render_strands_depth,
    render_strands_mask,
    render_strands_shaded,
    strand_shading,
)

__all__ = [
    "MeshRaster", "composite_mesh_shaded", "default_light", "dilate_texture", "rasterize_mesh",
    "rasterize_uv", "render_mesh_depth", "render_mesh_face_ids", "render_mesh_mask",
    "render_mesh_shaded", "render_mesh_textured", "shade_mesh_linear", "srgb_to_linear",
    "texel_normals", "texel_positions",
    "voxelize_mesh", "StrandRaster", "fill_small_holes", "hair_mask_from_strands",
    "rasterize_strands", "render_orientation_map", "render_strands_depth",
    "render_strands_mask", "render_strands_shaded", "strand_shading",
]
