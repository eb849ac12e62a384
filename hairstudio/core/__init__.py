"""Core types and the stage pipeline: cameras, meshes, strands, volumes, stages, cache.

Imports nothing else of hairstudio and never imports Qt.
"""

from hairstudio.core.camera import Camera, STANDARD_VIEWS
from hairstudio.core.errors import Cancelled, InputError
from hairstudio.core.mesh import TriangleMesh
from hairstudio.core.strands import Strands
from hairstudio.core.volume import Volume

__all__ = ["Camera", "STANDARD_VIEWS", "Cancelled", "InputError", "TriangleMesh", "Strands", "Volume"]
