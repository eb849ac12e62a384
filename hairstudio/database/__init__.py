"""Hairstyles: the procedural generator and the hair database built from it (paper Sec. 4.1.1).

- :mod:`~hairstudio.database.procedural`: :class:`HairStyle` and :func:`grow_style`.
- :mod:`~hairstudio.database.styles`: the deterministic list of database styles.
- :mod:`~hairstudio.database.store`: :class:`HairDatabase` (build, cache, load).
- :mod:`~hairstudio.database.imports`: :func:`import_data_models` (USC-HairSalon ``.data``).
- :mod:`~hairstudio.database.occupancy`: hair volumes, packing, boundary voxels.

The names below are imported on first use, so ``import hairstudio.database.procedural``
stays light.
"""

_EXPORTS = {
    "HairStyle": "procedural", "grow_style": "procedural",
    "DatabaseModel": "model", "HairDatabase": "store", "UnknownModelError": "store",
    "default_cache_dir": "store", "import_data_models": "imports",
    "database_styles": "styles", "describe_style": "styles",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
