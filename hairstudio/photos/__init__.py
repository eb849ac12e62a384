"""New projects from a user's own photos: loading, views, first-guess cameras and masks.

``hairstudio new`` and the window's File > New from photos... call :func:`new_project`
(``project.py``); the pieces are ``loading.py`` (any photo to a working-size RGB array),
``detect.py`` (the person's silhouette, the face and its landmarks), ``views.py`` (which
side a photo shows), ``camera_guess.py`` (the reference head fitted to the face or the
silhouette) and ``mask_guess.py`` (GrabCut seeded from those). Imports core, io, head,
render and stages; never gui.
"""
