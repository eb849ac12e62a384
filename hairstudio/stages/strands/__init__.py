"""The strands (paper Secs. 4.4-4.6): a 3D direction field, guides, the fill, the detail.

- :mod:`.field` — stage ``field`` (Sec. 4.4): the 3D direction and normal fields in the hair
  volume;
- :mod:`.laplace` — smooth vector fields on voxel domains (graph-Laplacian least squares);
- :mod:`.guides` — stage ``guides`` (Sec. 4.5, step 1): guide strands from blue-noise roots;
- :mod:`.tracing` — strand integration through a direction field (numba kernels);
- :mod:`.grow` — stage ``grow`` (Sec. 4.5): the full set of strands, skinned from the guides;
- :mod:`.skinning` — the fill by linear blend skinning on the guides (Hu et al. 2015);
- :mod:`.refine` — stage ``refine`` (Sec. 4.6): strand detail;
- :mod:`.helix` — piecewise helix fitting, the refinement's detail (Cherin et al. 2014);
- :mod:`.mask_constraint` — stage ``constrain`` (Sec. 4.5): every strand inside every mask.
"""
