"""The reconstruction's stages, grouped by the paper's sections, and the graph that wires them.

The sub-packages read like the pipeline, each importing only those before it
(import-linter's ``stages`` layers contract in ``setup.cfg``):

- :mod:`.inputs` — Sec. 4: the photos' hair masks, the cameras, and which views see a point;
- :mod:`.shape` — Sec. 4.1: the rough hair shape (retrieve, smooth, deform, clip) -> G;
- :mod:`.surface` — Secs. 4.2-4.3: G remeshed with a UV atlas, and its synthesized texture;
- :mod:`.orientation` — Sec. 4.4: the hair direction texture on G;
- :mod:`.strands` — Secs. 4.4-4.6: the 3D direction field, guides, fill, refinement and the
  mask constraint.

:mod:`.graph` is the one place that wires the stages into nodes and holds the presets.
"""
