"""A :class:`~hairstudio.gui.session.Session`'s files: open, save, export. Qt-free.

A session opens from a ``.hairstudio`` project or a ``cameras.json`` (with the
``strokes.json`` beside it), saves as a project, and exports every output of
``hairstudio reconstruct``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hairstudio.stages.graph import GRAPH, PRESETS, STAGE_ORDER


def project_params(project, path) -> tuple[dict, list]:
    """The params of a read project, by node, and the fields this version lacks.

    Raises
    ------
    InputError
        Naming ``path`` and the field (``project.json.params.grow.strand_count: expected
        int, not 'many'``).
    """
    from hairstudio.core.errors import InputError
    from hairstudio.io.project_file import dataclass_types, decode_params

    classes = {name: stage.Params for name, (stage, _) in GRAPH.items()}
    types = dataclass_types(classes.values())
    params, dropped = {}, []
    for node, data in project.params.items():
        if node not in classes:
            continue
        where = f"project.json.params.{node}"
        try:
            params[node], lost = decode_params(classes[node], data, types, where)
        except InputError as error:
            raise InputError(path, error.problem) from None
        except RecursionError:
            raise InputError(path, f"{where}: nested too deeply") from None
        dropped += [f"{node}.{name}" for name in lost]
    return params, dropped


class ProjectFiles:
    """Opening, saving and exporting (a mixin of :class:`~hairstudio.gui.session.Session`)."""

    # --- project ---------------------------------------------------------------------
    def save(self, path, extras: dict | None = None) -> None:
        """Write the project file (atomically); raises InputError when it cannot."""
        from hairstudio.io.project_file import write_project

        write_project(path, self.capture, self.preset, self.all_params(), self.selected,
                      self.params("segment").strokes, self.direction_strokes(), extras)

    @classmethod
    def open(cls, path, **kwargs):
        """A session (of ``cls``) from a project file or a ``cameras.json``; raises InputError."""
        from hairstudio.head import HeadModel
        from hairstudio.io.cameras_file import read_cameras
        from hairstudio.io.project_file import SUFFIX, read_project

        path = Path(path)
        if path.suffix != SUFFIX:
            session = cls(read_cameras(path), HeadModel.reference(), **kwargs)
            session._load_strokes_beside(path)
            return session
        project = read_project(path)
        params, dropped = project_params(project, path)
        if project.preset not in PRESETS:
            from hairstudio.core.errors import InputError

            raise InputError(path, f"project.json.preset: expected one of {', '.join(PRESETS)}, "
                                   f"not {project.preset!r}")
        kwargs.setdefault("preset", project.preset)
        session = cls(project.capture, HeadModel.reference(), params=params,
                      project_path=str(path), **kwargs)
        if project.selected in STAGE_ORDER:
            session.selected = project.selected
        session.extras = project.extras
        if dropped:
            session.log.emit(f"ignored parameters this version lacks: {', '.join(dropped)}", "warning")
        return session

    def _load_strokes_beside(self, cameras_json: Path) -> None:
        """Take the strokes of a ``strokes.json`` next to ``cameras.json`` (the command line's)."""
        from hairstudio.io.strokes_file import FILE_NAME, read_strokes

        path = cameras_json.parent / FILE_NAME
        if not path.is_file():
            return
        strokes = read_strokes(path, self.capture.names,
                               {v.name: (v.camera.width, v.camera.height) for v in self.capture.views})
        self.pipeline.set_params("segment", dataclasses.replace(
            self.params("segment"), strokes=strokes.segment_strokes()))
        if self.supports_direction_strokes:
            self.pipeline.set_params("orient", dataclasses.replace(
                self.params("orient"), strokes=strokes.direction_strokes()))
        self._keys = None

    def export(self, folder) -> dict:
        """Write every output of ``reconstruct`` into ``folder``; needs every node up to date.

        Returns the report. Raises InputError when a stage is not computed yet.
        """
        from hairstudio.core.errors import InputError
        from hairstudio.io.project_file import strokes_of
        from hairstudio.io.strokes_file import FILE_NAME, write_strokes
        from hairstudio.reconstruction import Reconstruction, make_report, write_outputs

        missing = [n for n in self.nodes if self.result(n) is None]
        if missing:
            raise InputError(None, f"run the pipeline first ({', '.join(missing)} not up to date)")
        results = {n: self.result(n) for n in self.nodes}
        reconstruction = Reconstruction(results, {n: self.seconds.get(n, 0.0) for n in self.nodes})
        report = make_report(reconstruction, self.capture, self.head, self.preset,
                             sum(reconstruction.seconds.values()), {"from": "hairstudio gui"})
        write_outputs(folder, reconstruction, self.capture, self.head, report)
        write_strokes(Path(folder) / FILE_NAME,
                      strokes_of(self.params("segment").strokes, self.direction_strokes()))
        return report

