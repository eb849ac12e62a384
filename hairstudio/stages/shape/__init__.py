"""The rough hair shape (paper Sec. 4.1): a database model fitted to the masks -> G.

- :mod:`.retrieve` — stage ``retrieve`` (Sec. 4.1.1): the database model (or the visual hull)
  the shape starts from;
- :mod:`.retrieval` — the fast Eq. 1 search over the database's silhouettes;
- :mod:`.visual_hull` — the masks' visual hull, aware of the head that hides hair;
- :mod:`.smooth` — stage ``smooth`` (Sec. 4.1.2): detail removal -> the closed mesh G_MC;
- :mod:`.deform` — stage ``deform`` (Sec. 4.1.3, Eq. 2): G_MC's silhouettes fitted to the
  masks -> G_DEF;
- :mod:`.contours` — mask contours and the thin-plate-spline warps between them;
- :mod:`.clip` — stage ``clip`` (Sec. 4.1.4): the outer hair surface G.
"""
