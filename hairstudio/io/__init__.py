"""File formats: strands, meshes, cameras, images, projects. Uses hairstudio.core only.

Each format lives in its own module (``strand_formats``, ``mesh_files``, ...); readers
raise :class:`hairstudio.core.errors.InputError` naming the file, and writers go through
:func:`hairstudio.io.atomic.atomic_write` so a crash never leaves a file that looks
complete. Import the module you need; this package imports none of them.
"""
