"""Multi-source patch-based hair texture synthesis on a surface (paper Secs. 4.2-4.3).

The pieces, each in its module:

- :mod:`.frames` — tangent frames (tangent = normal x +y, as the paper) and random numbers
  that do not depend on thread scheduling;
- :mod:`.flow` — the hair-flow line field from the photos that turns the tangent frames
  (so a patch's rotation is measured from the strands, not from the slope);
- :mod:`.patches` — per scale, which texels each vertex's m x m tangent-plane patch covers,
  and the ring scan order from the top vertex;
- :mod:`.sources` — per photo and scale, the surface seen in each pixel (its local frame
  in image space), the source region S and the photo's colours on the texels;
- :mod:`.patchmatch` — the nearest-neighbour field: initialisation, propagation through the
  local-frame transform (paper Fig. 6), random search, patch distances;
- :mod:`.voting` — the colour voting of Eq. 5;
- :mod:`.poisson` — the screened Poisson solve on the atlas with seams stitched in 3D;
- :mod:`.multisource` — Algorithm 1, coarse to fine, as a generator that streams textures.
"""
