"""The hair surface and its texture (paper Secs. 4.2-4.3).

- :mod:`.remesh` — stage ``remesh`` (Sec. 4.2.1): G uniformly remeshed at four scales, with
  a UV atlas;
- :mod:`.synthesize` — stage ``synthesize``: the hair texture on G (the paper's multi-source
  synthesis, or the blend baseline);
- :mod:`.synthesis` — the synthesis's pieces (frames, flow, patches, sources, PatchMatch,
  voting, screened Poisson, Algorithm 1).
"""
