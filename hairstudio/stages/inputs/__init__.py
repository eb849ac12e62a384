"""The inputs (paper Sec. 4, Fig. 2): what each photo shows and where its camera is.

- :mod:`.segment` — stage ``segment``: a hair mask per view, edited by the user's strokes;
- :mod:`.cameras` — stage ``cameras``: an orthographic camera per view with the user's
  adjustments (translate, scale, roll, yaw);
- :mod:`.projection` — which views see which texels of the hair surface, and how squarely
  (shared by the texture and orientation stages).
"""
