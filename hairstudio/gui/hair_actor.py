"""The strands' VTK actor with the hair shading: VTK's polydata shader with Kajiya-Kay
lighting put in (:mod:`hairstudio.render.hair_view` holds the model and its GLSL).

Qt-free; VTK is touched on the GUI thread only (the viewport calls these). The shader
needs one uniform per frame, the camera's rotation: :func:`update_view` sets it on every
hair actor before each render (the viewport calls it from the renderer's ``StartEvent``).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from vtkmodules.vtkCommonDataModel import vtkDataObject
from vtkmodules.vtkRenderingCore import vtkActor, vtkPolyDataMapper

from hairstudio.render import hair_view

#: ``(shader stage, tag, code)`` of the replacements, in order.
REPLACEMENTS = (
    ("vertex", "//VTK::Normal::Dec", hair_view.VERTEX_DECLARATIONS),
    ("vertex", "//VTK::Normal::Impl", hair_view.VERTEX_BODY),
    ("fragment", "//VTK::Normal::Dec", hair_view.FRAGMENT_DECLARATIONS),
    ("fragment", "//VTK::Light::Impl", hair_view.fragment_code()),
)


def hair_actor(data: pv.PolyData, line_width: float = 1.0) -> vtkActor:
    """An actor drawing ``data``'s poly-lines in their ``rgb`` colours lit as hair.

    Parameters
    ----------
    data : pyvista.PolyData
        With the point arrays ``rgb`` (uint8), ``hair_tangent`` and ``hair_shade``
        (:func:`hairstudio.gui.layers.add_hair_shading`).
    line_width : float
        Pixels.
    """
    mapper = vtkPolyDataMapper()
    mapper.SetInputData(data)
    mapper.SetScalarModeToUsePointFieldData()
    mapper.SelectColorArray("rgb")
    mapper.SetColorModeToDirectScalars()
    mapper.ScalarVisibilityOn()
    points = vtkDataObject.FIELD_ASSOCIATION_POINTS
    mapper.MapDataArrayToVertexAttribute(hair_view.TANGENT_ATTRIBUTE, "hair_tangent", points, -1)
    mapper.MapDataArrayToVertexAttribute(hair_view.SHADE_ATTRIBUTE, "hair_shade", points, -1)
    actor = vtkActor()
    actor.SetMapper(mapper)
    actor.GetProperty().LightingOff()
    actor.GetProperty().SetLineWidth(line_width)
    shaders = actor.GetShaderProperty()
    for stage, tag, code in REPLACEMENTS:
        add = (shaders.AddVertexShaderReplacement if stage == "vertex"
               else shaders.AddFragmentShaderReplacement)
        add(tag, True, code, False)
    uniforms = shaders.GetVertexCustomUniforms()
    uniforms.SetUniformMatrix3x3(hair_view.ROTATION_UNIFORM, [1, 0, 0, 0, 1, 0, 0, 0, 1])
    low, high = np.asarray(data.bounds).reshape(3, 2).T
    uniforms.SetUniform3f(hair_view.CENTRE_UNIFORM, [float(v) for v in (low + high) / 2])
    uniforms.SetUniformf(hair_view.RADIUS_UNIFORM, float(max(np.max(high - low) / 2, 1e-3)))
    return actor


def update_view(actors, camera) -> None:
    """Give each hair actor the rotation of ``camera`` (a vtkCamera) for this frame."""
    if not actors:
        return
    matrix = camera.GetModelViewTransformMatrix()
    rotation = hair_view.view_rotation([matrix.GetElement(i, j) for i in range(4)
                                        for j in range(4)])
    for actor in actors:
        actor.GetShaderProperty().GetVertexCustomUniforms().SetUniformMatrix3x3(
            hair_view.ROTATION_UNIFORM, rotation)
