"""Import a USD file into a real Blender (``bpy``) and describe what landed, as JSON.

Run as a script by a Python that has ``bpy`` (Blender as a module; its own virtual
environment, since bpy pins numpy below 2)::

    python blender_import.py FILE.usdc

It imports only ``bpy``, ``numpy`` (bpy's) and the standard library, never hairstudio, and
prints one JSON object: Blender's version, the import's seconds, and per object its name,
type, parent, and for ``CURVES`` objects the curve and point counts, the world-space
bounding box (Blender is Z-up: the importer turns the stage's Y-up), the radius range and
the attribute names; for meshes the vertex and face counts and the UV maps.
"""

import json
import sys
import time


def describe_curves(obj, numpy):
    curves = obj.data
    count = len(curves.points)
    positions = numpy.zeros(3 * count, numpy.float32)
    curves.attributes["position"].data.foreach_get("vector", positions)
    positions = positions.reshape(-1, 3).astype(numpy.float64)
    matrix = numpy.array(obj.matrix_world, dtype=numpy.float64)
    world = positions @ matrix[:3, :3].T + matrix[:3, 3]
    radius = numpy.zeros(count, numpy.float32)
    if "radius" in curves.attributes:
        curves.attributes["radius"].data.foreach_get("value", radius)
    finite = bool(numpy.isfinite(radius).all())
    return {
        "curves": len(curves.curves),
        "points": count,
        "bbox_min": world.min(axis=0).tolist() if count else None,
        "bbox_max": world.max(axis=0).tolist() if count else None,
        "radius_min": float(radius.min()) if count else None,
        "radius_max": float(radius.max()) if count else None,
        "radius_finite": finite,
        "radius_first": radius[:8].tolist(),
        "attributes": sorted(a.name for a in curves.attributes),
        "surface_uv": curves.attributes["surface_uv_coordinate"].domain
        if "surface_uv_coordinate" in curves.attributes else None,
    }


def main(path):
    import bpy
    import numpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    started = time.perf_counter()
    result = bpy.ops.wm.usd_import(filepath=path)
    seconds = time.perf_counter() - started
    objects = []
    for obj in bpy.context.scene.objects:
        entry = {"name": obj.name, "type": obj.type,
                 "parent": obj.parent.name if obj.parent else None}
        if obj.type == "CURVES":
            entry.update(describe_curves(obj, numpy))
        elif obj.type == "MESH":
            entry.update({"vertices": len(obj.data.vertices), "faces": len(obj.data.polygons),
                          "uv_maps": [uv.name for uv in obj.data.uv_layers]})
        objects.append(entry)
    print(json.dumps({"blender": bpy.app.version_string, "result": sorted(result),
                      "import_seconds": seconds, "objects": objects}))


if __name__ == "__main__":
    main(sys.argv[1])
