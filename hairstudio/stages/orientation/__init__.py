"""The hair direction texture on G (paper Sec. 4.4).

- :mod:`.orient` — stage ``orient``: the direction texture from the synthesized texture (or
  the photos), with the user's direction strokes;
- :mod:`.gabor` — 2D orientation of an image with a Gabor filter bank (Chai et al. 2012);
- :mod:`.direction_texture` — that orientation measured per texel in its tangent plane;
- :mod:`.surface_lookup` — texture lookups of 3D points near G, across the atlas's seams;
- :mod:`.disambiguate` — root-to-tip signs of the undirected orientation (Chai et al. 2013);
- :mod:`.model_prior` — their soft prior from the retrieved model's strands, carried by
  the deformation.
"""
