"""The 3D view: the head and the selected stage's result, in a pyvistaqt.QtInteractor.

VTK is touched only here, on the GUI thread. What to draw comes from
:func:`hairstudio.gui.layers.layers_for`; previews of a running stage (the synthesis's
intermediate textures) replace the surface's texture in place, so the user watches the
texture form. Strands are lit as hair (:mod:`hairstudio.gui.hair_actor`) unless
:meth:`Viewport.set_hair_shading` turns that off for the flat per-strand shades; the
turntable turns the view around the head along :func:`hairstudio.render.turntable.
turntable_cameras`' path.
"""

from __future__ import annotations

import os

os.environ.setdefault("QT_API", "pyqt6")  # pyvistaqt goes through qtpy: use our binding

import numpy as np
import pyvista as pv
from pyvistaqt import QtInteractor
from PyQt6.QtCore import QTimer, pyqtSignal
from PyQt6.QtWidgets import QVBoxLayout, QWidget

from hairstudio.gui import hair_actor
from hairstudio.gui import layers as layer_adapters
from hairstudio.gui.theme import VIEWPORT_BACKGROUND
from hairstudio.render.turntable import turntable_cameras
from hairstudio.stages.graph import STAGE_ORDER

#: Faces of the head as drawn (the reference head has 60,000; a fifth draws five times faster).
HEAD_FACES = 12_000
#: Steps of the turntable (one turn) and milliseconds between them (the movies' 12 frames
#: a second; a slower frame just delays the next step).
TURNTABLE_STEPS = 36
TURNTABLE_MS = 83


class Viewport(QWidget):
    """The 3D view of a session.

    Signals
    -------
    point_picked(point)
        A right-click on a surface: the (3,) world point.
    turntable_finished()
        The turntable stopped (its turn done, or :meth:`stop_turntable`).
    """

    point_picked = pyqtSignal(object)
    turntable_finished = pyqtSignal()

    def __init__(self, session, parent=None, hair_shading: bool = True):
        super().__init__(parent)
        self.session = session
        self.hair_shading = hair_shading
        self._hair_actors: list = []
        self._drawn: list = []
        # No MSAA and no periodic re-render: software GL (llvmpipe) pays for every frame.
        self.plotter = QtInteractor(self, auto_update=False, multi_samples=0)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.plotter)
        self.plotter.set_background(VIEWPORT_BACKGROUND[1], top=VIEWPORT_BACKGROUND[0])
        self.plotter.enable_parallel_projection()
        self.plotter.enable_surface_point_picking(callback=self._on_pick, show_message=False,
                                                  show_point=False, left_clicking=False)
        head = layer_adapters.head_layer(session.head, HEAD_FACES)
        self._head_actor = self.plotter.add_mesh(head.data, name="head", **head.style)
        self._actors: list = []
        self._shown = None
        self._preview_node = None
        self.previews_shown = 0
        self._pick_actor = None
        self._caption = None
        self.caption = ""
        self._render_timer = QTimer(self)
        self._render_timer.setSingleShot(True)
        self._render_timer.setInterval(0)
        self._render_timer.timeout.connect(self._render_now)
        self._turntable_timer = QTimer(self)
        self._turntable_timer.setInterval(TURNTABLE_MS)
        self._turntable_timer.timeout.connect(self._turntable_step)
        self._turntable: list = []
        self.turntable_steps_shown = 0
        self._detail: dict = {"moving": [], "still": []}
        #: Smooth moving frames too (FXAA; they are drawn without by default).
        self.camera_moving_fxaa = False
        self.plotter.renderer.AddObserver("StartEvent", lambda *_: self._before_frame())
        self._set_anti_aliasing(hair_shading)
        session.selection_changed.connect(lambda node: self.refresh())
        session.result_ready.connect(self._on_result)
        session.preview.connect(self._on_preview)
        session.cameras_changed.connect(self._on_cameras)
        session.picked.connect(self._show_pick)
        self._framed = False
        self.reset_view()
        self.refresh()

    # --- what is drawn ---------------------------------------------------------------
    def request_render(self) -> None:
        """Render once the event loop is free (many changes in one turn cost one frame)."""
        self._render_timer.start()

    def _render_now(self) -> None:
        if not getattr(self.plotter, "_closed", False):
            self.plotter.render()

    def context(self) -> layer_adapters.Context:
        return layer_adapters.Context(
            surface=self.session.result("remesh"), hair_colour=self.session.hair_colour,
            cameras=self.session.cameras(),
            photos={v.name: v.image for v in self.session.capture.views},
            masks=self.session.masks(), hair_shading=self.hair_shading)

    def shown(self) -> tuple | None:
        """(node, key) of what the view draws."""
        return self._shown

    def refresh(self) -> None:
        """Draw the selected node's result, or its nearest computed ancestor's meanwhile."""
        node = self.session.selected
        keys = self.session.keys()
        shown = node
        result = self.session.result(node)
        if result is None:
            for candidate in reversed(STAGE_ORDER[:STAGE_ORDER.index(node)]):
                if candidate in self.session.pipeline.upstream(node):
                    result = self.session.result(candidate)
                    if result is not None:
                        shown = candidate
                        break
        key = (shown, keys[shown] if result is not None else None)
        if node == "cameras":
            key = key + (tuple(c.P.tobytes() for c in self.session.cameras().values()),)
        if key == self._shown:
            return
        self._shown = key
        self._preview_node = None
        try:
            self._draw(layer_adapters.layers_for(shown, result, self.context()))
            caption = layer_adapters.describe(shown, result)
        except Exception as error:  # a result this version cannot draw must not stop the window
            self._draw([])
            caption = f"cannot draw it: {type(error).__name__}: {error}"
            self.session.log.emit(f"cannot draw {shown}: {caption}", "warning")
        if shown != node:
            caption = f"{node} not computed yet; showing {shown}" + (f": {caption}" if caption else "")
        self.set_caption(f"{node}  {caption}" if shown == node else caption)
        self.request_render()

    def set_caption(self, text: str) -> None:
        """The line in the view's upper left corner (what is shown)."""
        if self._caption is None:
            self._caption = self.plotter.add_text(text, position="upper_left", font_size=9,
                                                  color="#e6e7ea", name="caption", render=False,
                                                  shadow=True)
        else:
            self._caption.SetText(2, text)  # 2: the upper left corner
        self.caption = text

    @property
    def camera_moving(self) -> bool:
        """The camera is being turned: VTK's interactor raises the render window's desired
        update rate while a mouse drags the view (as it does for VTK's level-of-detail
        actors); the turntable counts too."""
        return (self.plotter.render_window.GetDesiredUpdateRate() > 1.0
                or self._turntable_timer.isActive())

    def _before_frame(self) -> None:
        # The hair shader reads the camera's rotation; many strands draw a subset while the
        # camera moves and all of them when it is still; FXAA smooths the still frames (a
        # third of a moving frame's time under software GL).
        hair_actor.update_view(self._hair_actors, self.plotter.renderer.GetActiveCamera())
        moving = self.camera_moving
        if self.hair_shading:
            self.plotter.renderer.SetUseFXAA(not moving or self.camera_moving_fxaa)
        if self._detail["moving"]:
            for actor in self._detail["moving"]:
                actor.SetVisibility(moving)
            for actor in self._detail["still"]:
                actor.SetVisibility(not moving)

    def set_hair_shading(self, on: bool) -> None:
        """Light strands as hair (True) or draw them in flat per-strand shades (False)."""
        if on == self.hair_shading:
            return
        self.hair_shading = on
        self._set_anti_aliasing(on)
        self._shown = None  # draw the shown result again, the other way
        self.refresh()

    def _set_anti_aliasing(self, on: bool) -> None:
        # FXAA: one screen pass, cheap next to multisampling under software GL.
        if on:
            self.plotter.enable_anti_aliasing("fxaa")
        else:
            self.plotter.disable_anti_aliasing()

    def _draw(self, layers) -> None:
        for actor in self._actors:
            self.plotter.remove_actor(actor, render=False)
        self._actors, self._hair_actors = [], []
        self._drawn = []
        self._detail = {"moving": [], "still": []}
        for layer in layers:
            style = dict(layer.style)
            if layer.texture is not None:
                style["texture"] = pv.Texture(layer.texture)
            if layer.data.n_points == 0:
                continue
            self._drawn.append(layer.data)
            if layer.hair:
                actor = hair_actor.hair_actor(layer.data, style.get("line_width", 1.0))
                self.plotter.add_actor(actor, reset_camera=False, render=False)
                self._hair_actors.append(actor)
                self._actors.append(actor)
                if layer.detail in self._detail:
                    self._detail[layer.detail].append(actor)
                continue
            self._actors.append(self.plotter.add_mesh(layer.data, reset_camera=False,
                                                      render=False, **style))
        if self._actors and not self._framed:
            self._framed = True  # frame the first result once; later ones keep the user's view
            self.plotter.reset_camera(render=False)

    def _on_result(self, node: str) -> None:
        if node == self.session.selected or self._shown is None or node != self._shown[0]:
            self.refresh()

    def _on_cameras(self) -> None:
        if self.session.selected == "cameras":
            self.refresh()

    def _on_preview(self, node: str, image) -> None:
        if node != self.session.selected:
            return
        if self._preview_node == node and self._actors and np.asarray(image).ndim == 3:
            # Same surface, new texture: swap it in place (cheap, once per synthesis iteration).
            self._actors[0].texture = pv.Texture(np.ascontiguousarray(np.asarray(image)[..., :3]))
        else:
            layers = layer_adapters.preview_layers(node, image, self.context())
            if not layers:
                return
            self._draw(layers)
            self._preview_node = node
            self._shown = (node, "preview")
            self.set_caption(f"{node}  running: intermediate result")
        self.previews_shown += 1
        self.request_render()

    # --- camera and picking ----------------------------------------------------------
    def look_from(self, camera) -> None:
        """Look along ``camera``'s direction, orthographic, framed like its photo."""
        centre, _ = camera.unproject([((camera.width - 1) / 2, (camera.height - 1) / 2)])
        focal = centre[0]
        position = focal - camera.direction * 1.5
        self.plotter.camera_position = [tuple(position), tuple(focal), tuple(camera.up)]
        self.plotter.camera.parallel_projection = True
        self.plotter.camera.parallel_scale = camera.height / 2 / camera.pixels_per_metre
        self.request_render()

    def reset_view(self) -> None:
        self.plotter.view_vector((0.35, 0.2, 1), viewup=(0, 1, 0))
        self.plotter.reset_camera()
        self.request_render()

    def shown_strands(self) -> tuple:
        """(Strands, (M, 3) uint8 colours or None) of the shown result; (None, None) when it
        holds no strands."""
        if self._shown is None or self._shown[1] in (None, "preview"):
            return None, None
        result = self.session.result(self._shown[0])
        return layer_adapters.strands_and_colors(result) if result is not None else (None, None)

    # --- turntable -----------------------------------------------------------------
    def turntable_path(self, steps: int = TURNTABLE_STEPS) -> list:
        """The cameras of ``hairstudio render --turntable`` around what is drawn and the head."""
        drawn = [np.asarray(data.points) for data in self._drawn]
        points = np.concatenate(drawn) if drawn else np.zeros((0, 3))
        head = self.session.head.mesh if self._head_actor.GetVisibility() else None
        if not len(points) and head is None:
            head = self.session.head.mesh
        return turntable_cameras(pv.PolyData(points) if len(points) else pv.PolyData(), head,
                                 frames=steps)

    @property
    def turntable_running(self) -> bool:
        return self._turntable_timer.isActive()

    def start_turntable(self, steps: int = TURNTABLE_STEPS) -> None:
        """Turn the view once around the head in ``steps`` steps (from the front)."""
        self._turntable = self.turntable_path(steps)
        self.turntable_steps_shown = 0
        self._turntable_step()
        self._turntable_timer.start()

    def stop_turntable(self) -> None:
        if self._turntable_timer.isActive() or self._turntable:
            self._turntable_timer.stop()
            self._turntable = []
            if not getattr(self.plotter, "_closed", False):
                self.request_render()  # all the strands again
            self.turntable_finished.emit()

    def _turntable_step(self) -> None:
        if self.turntable_steps_shown >= len(self._turntable):
            self.stop_turntable()
            return
        self.look_from(self._turntable[self.turntable_steps_shown])
        self.turntable_steps_shown += 1

    def set_head_visible(self, visible: bool) -> None:
        self._head_actor.SetVisibility(visible)
        self.request_render()

    def _on_pick(self, point) -> None:
        if point is not None:
            self.point_picked.emit(np.asarray(point, dtype=np.float64))

    def _show_pick(self, point) -> None:
        if self._pick_actor is not None:
            self.plotter.remove_actor(self._pick_actor, render=False)
            self._pick_actor = None
        if point is not None:
            self._pick_actor = self.plotter.add_mesh(pv.Sphere(radius=0.003, center=point), color="#50ffff",
                                                     reset_camera=False, render=False,
                                                     pickable=False)
        self.request_render()

    def screenshot(self) -> np.ndarray:
        """(H, W, 3) uint8 of the 3D view as drawn now."""
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(return_img=True))[..., :3]

    def close(self) -> None:
        self.stop_turntable()
        self.plotter.close()
