"""How the window shows a pipeline node: its title, paper section and state. Qt-free."""

from __future__ import annotations

from dataclasses import dataclass

from hairstudio.stages.graph import GRAPH

#: Stage titles for people, with the paper's section.
STAGE_TITLES = {
    "segment": ("Segment", "4", "hair masks from the photos and your strokes"),
    "cameras": ("Cameras", "4", "an orthographic camera per photo, with your adjustments"),
    "retrieve": ("Retrieve", "4.1.1", "the database hairstyle that fits the masks best"),
    "smooth": ("Smooth", "4.1.2", "a smooth closed hull of it, G_MC"),
    "deform": ("Deform", "4.1.3", "G_MC bent to the masks, G_DEF"),
    "clip": ("Clip", "4.1.4", "the outer hair surface G"),
    "remesh": ("Remesh", "4.2.1", "uniform remesh and UV atlas of G"),
    "synthesize": ("Synthesize", "4.2-4.3", "the hair texture on G"),
    "orient": ("Orient", "4.4", "hair directions on G, your direction strokes"),
    "field": ("Field", "4.4", "the 3D direction field in the hair volume"),
    "guides": ("Guides", "4.5", "guide strands traced through the field"),
    "grow": ("Grow", "4.5", "strands grown from the scalp"),
    "refine": ("Refine", "4.6", "strand detail"),
    "constrain": ("Constrain", "4.5", "every strand inside every hair mask"),
    "color": ("Color", "4.2-4.3", "the hair texture's colour on every strand vertex"),
}


def stage_title(node: str) -> tuple[str, str, str]:
    """(title, paper section, what it does) of a node; a new stage gets its docstring's line."""
    if node in STAGE_TITLES:
        return STAGE_TITLES[node]
    stage = GRAPH[node][0] if node in GRAPH else None
    doc = (type(stage).__doc__ or "").strip().splitlines() if stage is not None else []
    return (node.capitalize(), "", doc[0].replace("``", "") if doc else "")


STATUS_LABELS = {"starting": "starting", "done": "up to date", "stale": "out of date",
                 "queued": "waiting", "running": "running", "failed": "failed"}


@dataclass(frozen=True)
class NodeState:
    """What the pipeline panel shows for one node.

    Attributes
    ----------
    status : str
        ``starting`` (the engine is not ready), ``done`` (up to date), ``stale`` (out of
        date), ``queued``, ``running`` or ``failed``.
    fraction : float
        Progress of a running node, 0 to 1.
    message : str
        The running stage's last message, or the failure.
    seconds : float or None
        Time of the last computation of a node that is up to date.
    """

    status: str
    fraction: float = 0.0
    message: str = ""
    seconds: float | None = None

    @property
    def label(self) -> str:
        if self.status == "running":
            return f"running {100 * self.fraction:.0f}%"
        if self.status == "done" and self.seconds and self.seconds >= 0.05:
            return f"up to date ({self.seconds:.1f} s)"
        return STATUS_LABELS[self.status]
