"""One photo with its overlays and the interaction tools that draw on it.

Scene coordinates are the photo's pixel coordinates (``u`` right, ``v`` down, pixel centres
at whole numbers), so strokes and picks need no conversion. The view only reports gestures
(``stroke_finished``, ``direction_finished``, ``adjustment_dragged``/``_finished``); the
window turns them into undoable edits.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
from PyQt6.QtCore import QPointF, QRectF, Qt, pyqtSignal
from PyQt6.QtGui import QBrush, QColor, QImage, QPainter, QPainterPath, QPen, QPixmap, QPolygonF
from PyQt6.QtWidgets import (QFrame, QGraphicsItem, QGraphicsPathItem, QGraphicsPixmapItem,
                             QGraphicsScene, QGraphicsView, QHBoxLayout, QLabel, QToolButton,
                             QVBoxLayout)

from hairstudio.stages.inputs.cameras import CameraAdjustment

TOOLS = ("navigate", "hair", "not_hair", "camera", "direction")
STROKE_COLOURS = {"hair": QColor(90, 230, 120, 170), "not_hair": QColor(240, 80, 80, 170)}
DIRECTION_COLOUR = QColor(255, 200, 60)
SILHOUETTE_COLOUR = QColor(255, 210, 60)
_GESTURES = itertools.count(1)
#: Wheel steps closer than this (seconds) are one scaling gesture, one undo step.
WHEEL_GESTURE_GAP = 0.8


def qimage(array: np.ndarray) -> QImage:
    """An (H, W, 3) or (H, W, 4) uint8 array as a QImage (copied)."""
    array = np.ascontiguousarray(array, dtype=np.uint8)
    height, width = array.shape[:2]
    fmt = QImage.Format.Format_RGBA8888 if array.shape[2] == 4 else QImage.Format.Format_RGB888
    return QImage(array.data, width, height, array.strides[0], fmt).copy()


def polyline_path(points) -> QPainterPath:
    path = QPainterPath()
    points = list(points)
    if points:
        path.moveTo(QPointF(*points[0]))
        for point in points[1:]:
            path.lineTo(QPointF(*point))
        if len(points) == 1:
            path.lineTo(QPointF(points[0][0] + 0.01, points[0][1]))
    return path


def arrow_path(points, head: float = 12.0) -> QPainterPath:
    """A polyline with an arrowhead at its last point (root to tip)."""
    path = polyline_path(points)
    if len(points) >= 2:
        (x0, y0), (x1, y1) = points[-2], points[-1]
        angle = math.atan2(y1 - y0, x1 - x0)
        for side in (-1, 1):
            tip = QPointF(x1 - head * math.cos(angle + side * 0.45),
                          y1 - head * math.sin(angle + side * 0.45))
            path.moveTo(QPointF(x1, y1))
            path.lineTo(tip)
    return path


class PhotoView(QGraphicsView):
    """A photo, its mask and result overlays, strokes, the head silhouette and a pick mark.

    Parameters
    ----------
    name : str
        The view's name.
    image : (H, W, 3) uint8
    session : Session
        Read for the current camera adjustment when a camera drag starts.
    """

    chosen = pyqtSignal(str)
    stroke_finished = pyqtSignal(str, str, object)
    direction_finished = pyqtSignal(str, object)
    adjustment_dragged = pyqtSignal(object)
    adjustment_finished = pyqtSignal(object, object)

    def __init__(self, name: str, image: np.ndarray, session, parent=None):
        super().__init__(parent)
        self.name, self.session = name, session
        self.image_size = (image.shape[1], image.shape[0])
        self.setScene(QGraphicsScene(self))
        self.setRenderHints(QPainter.RenderHint.Antialiasing | QPainter.RenderHint.SmoothPixmapTransform)
        self.setBackgroundBrush(QBrush(QColor("#111214")))
        self.setFrameShape(QFrame.Shape.NoFrame)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setMinimumSize(160, 160)
        self._photo = self._pixmap_item(image, 0)
        self._mask = self._pixmap_item(None, 1)
        self._result = self._pixmap_item(None, 2)
        self._silhouette = self._path_item(SILHOUETTE_COLOUR, 2.0, cosmetic=True, z=4)
        self._strokes: list[QGraphicsPathItem] = []
        self._live = self._path_item(QColor(255, 255, 255, 200), 9.0, z=6)
        self._pick = self._pick_item()
        self.setSceneRect(QRectF(-0.5, -0.5, *self.image_size))
        self.tool = "navigate"
        self.brush_width = 9
        self._drag = None
        self._zoomed = False
        self._wheel_gesture = (0, 0.0)

    # --- items ---------------------------------------------------------------------------
    def _pixmap_item(self, image, z: int) -> QGraphicsPixmapItem:
        item = QGraphicsPixmapItem()
        item.setOffset(-0.5, -0.5)
        item.setZValue(z)
        item.setTransformationMode(Qt.TransformationMode.SmoothTransformation)
        if image is not None:
            item.setPixmap(QPixmap.fromImage(qimage(image)))
        self.scene().addItem(item)
        return item

    def _path_item(self, colour: QColor, width: float, cosmetic: bool = False, z: int = 5):
        item = QGraphicsPathItem()
        pen = QPen(colour, width, Qt.PenStyle.SolidLine, Qt.PenCapStyle.RoundCap,
                   Qt.PenJoinStyle.RoundJoin)
        pen.setCosmetic(cosmetic)
        item.setPen(pen)
        item.setZValue(z)
        self.scene().addItem(item)
        return item

    def _pick_item(self) -> QGraphicsPathItem:
        path = QPainterPath()
        path.addEllipse(QPointF(0, 0), 7, 7)
        for dx, dy in ((1, 0), (0, 1)):
            path.moveTo(QPointF(-12 * dx, -12 * dy))
            path.lineTo(QPointF(12 * dx, 12 * dy))
        item = QGraphicsPathItem(path)
        pen = QPen(QColor(80, 255, 255), 2)
        pen.setCosmetic(True)
        item.setPen(pen)
        item.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
        item.setZValue(8)
        item.hide()
        self.scene().addItem(item)
        return item

    # --- what is shown -------------------------------------------------------------------
    def set_overlay(self, which: str, rgba: np.ndarray | None) -> None:
        """Show an RGBA overlay (``mask`` or ``result``), or hide it with None."""
        item = self._mask if which == "mask" else self._result
        if rgba is None:
            item.hide()
            return
        item.setPixmap(QPixmap.fromImage(qimage(rgba)))
        item.show()

    def overlay_visible(self, which: str) -> bool:
        return (self._mask if which == "mask" else self._result).isVisible()

    def set_silhouette(self, contours) -> None:
        """The reference head's outline (list of (N, 2) pixel polygons), or None."""
        if not contours:
            self._silhouette.hide()
            return
        path = QPainterPath()
        for contour in contours:
            path.addPolygon(QPolygonF([QPointF(float(u), float(v)) for u, v in contour]))
            path.closeSubpath()
        self._silhouette.setPath(path)
        self._silhouette.show()

    def set_strokes(self, segment_strokes, direction_strokes, width: float) -> None:
        """Draw the view's strokes: ``[(kind, points)]`` and ``[points]`` (root to tip)."""
        for item in self._strokes:
            self.scene().removeItem(item)
        self._strokes = []
        for kind, points in segment_strokes:
            item = self._path_item(STROKE_COLOURS[kind], width, z=5)
            item.setPath(polyline_path(points))
            self._strokes.append(item)
        for points in direction_strokes:
            item = self._path_item(DIRECTION_COLOUR, 3.0, z=5)
            item.setPath(arrow_path(points))
            self._strokes.append(item)

    def set_pick(self, uv) -> None:
        if uv is None:
            self._pick.hide()
        else:
            self._pick.setPos(QPointF(float(uv[0]), float(uv[1])))
            self._pick.show()

    def pick_position(self):
        return (self._pick.pos().x(), self._pick.pos().y()) if self._pick.isVisible() else None

    def set_tool(self, tool: str) -> None:
        self.tool = tool
        cursors = {"navigate": Qt.CursorShape.OpenHandCursor, "camera": Qt.CursorShape.SizeAllCursor}
        self.viewport().setCursor(cursors.get(tool, Qt.CursorShape.CrossCursor))

    # --- zoom ----------------------------------------------------------------------------
    def fit(self) -> None:
        self.fitInView(self.sceneRect(), Qt.AspectRatioMode.KeepAspectRatio)
        self._zoomed = False

    def resizeEvent(self, event) -> None:  # noqa: N802
        super().resizeEvent(event)
        if not self._zoomed:
            self.fit()

    def mouseDoubleClickEvent(self, event) -> None:  # noqa: N802
        if self.tool == "navigate":
            self.fit()
        super().mouseDoubleClickEvent(event)

    def wheelEvent(self, event) -> None:  # noqa: N802
        steps = event.angleDelta().y() / 120.0
        if self.tool == "camera":
            self._wheel_scale(steps)
            return
        factor = 1.15 ** steps
        self.scale(factor, factor)
        self._zoomed = True

    def _wheel_scale(self, steps: float) -> None:
        gesture, last = self._wheel_gesture
        now = time.monotonic()
        if now - last > WHEEL_GESTURE_GAP:
            gesture = next(_GESTURES)
        self._wheel_gesture = (gesture, now)
        current = self.session.adjustment(self.name)
        adjustment = CameraAdjustment(self.name, current.shift_u, current.shift_v,
                                      round(current.scale * 1.01 ** steps, 5),
                                      current.rotation_degrees)
        self.adjustment_finished.emit(adjustment, ("wheel", self.name, gesture))

    # --- gestures ------------------------------------------------------------------------
    def _scene_point(self, event) -> tuple[float, float]:
        point = self.mapToScene(event.position().toPoint())
        return (point.x(), point.y())

    def mousePressEvent(self, event) -> None:  # noqa: N802
        button = event.button()
        point = self._scene_point(event)
        if self.tool == "navigate" or button == Qt.MouseButton.MiddleButton:
            self.chosen.emit(self.name)
            self._drag = ("pan", event.position(), None)
            return
        if self.tool in ("hair", "not_hair", "direction") and button == Qt.MouseButton.LeftButton:
            self._drag = ("line", [point], None)
            width = self.brush_width if self.tool != "direction" else 3.0
            colour = STROKE_COLOURS.get(self.tool, DIRECTION_COLOUR)
            pen = self._live.pen()
            pen.setColor(colour)
            pen.setWidthF(width)
            self._live.setPen(pen)
            self._live.setPath(polyline_path([point]))
            self._live.show()
        elif self.tool == "camera":
            rotate = button == Qt.MouseButton.RightButton or bool(
                event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
            self._drag = ("rotate" if rotate else "move", point, self.session.adjustment(self.name))

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._drag is None:
            return
        kind, start, base = self._drag
        if kind == "pan":
            delta = event.position() - start
            self._drag = ("pan", event.position(), None)
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - int(delta.x()))
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - int(delta.y()))
            return
        point = self._scene_point(event)
        if kind == "line":
            if math.dist(point, start[-1]) >= 1.0:
                start.append(point)
                path = arrow_path(start) if self.tool == "direction" else polyline_path(start)
                self._live.setPath(path)
            return
        self.adjustment_dragged.emit(self._dragged_adjustment(kind, start, base, point))

    def _dragged_adjustment(self, kind, start, base: CameraAdjustment, point) -> CameraAdjustment:
        if kind == "move":
            return CameraAdjustment(self.name, round(base.shift_u + point[0] - start[0], 3),
                                    round(base.shift_v + point[1] - start[1], 3),
                                    base.scale, base.rotation_degrees)
        centre = ((self.image_size[0] - 1) / 2 + base.shift_u, (self.image_size[1] - 1) / 2 + base.shift_v)
        before = math.atan2(start[1] - centre[1], start[0] - centre[0])
        after = math.atan2(point[1] - centre[1], point[0] - centre[0])
        # v points down, so a screen counter-clockwise turn lowers atan2(v, u).
        turn = -math.degrees(after - before)
        turn = (turn + 180.0) % 360.0 - 180.0
        return CameraAdjustment(self.name, base.shift_u, base.shift_v, base.scale,
                                round(base.rotation_degrees + turn, 3))

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._drag is None:
            return
        kind, start, base = self._drag
        self._drag = None
        if kind == "line":
            self._live.hide()
            points = [(round(u, 2), round(v, 2)) for u, v in start]
            if self.tool == "direction":
                if len(points) >= 2:
                    self.direction_finished.emit(self.name, points)
            else:
                self.stroke_finished.emit(self.name, self.tool, points)
        elif kind in ("move", "rotate"):
            adjustment = self._dragged_adjustment(kind, start, base, self._scene_point(event))
            self.adjustment_finished.emit(adjustment, None)


class PhotoPanel(QFrame):
    """A photo view with a title bar: the view's name, its direction, and "look from here"."""

    def __init__(self, name: str, image: np.ndarray, direction, session, parent=None):
        super().__init__(parent)
        self.setObjectName("photo")
        self.view = PhotoView(name, image, session, self)
        title = QLabel(name)
        title.setObjectName("title")
        info = QLabel(f"looks along ({direction[0]:+.0f}, {direction[1]:+.0f}, {direction[2]:+.0f})")
        info.setObjectName("muted")
        self.look = QToolButton()
        self.look.setText("3D")
        self.look.setToolTip(f"Turn the 3D view to look from the {name} photo's camera")
        header = QHBoxLayout()
        header.setContentsMargins(6, 3, 4, 0)
        header.addWidget(title)
        header.addWidget(info)
        header.addStretch(1)
        header.addWidget(self.look)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.setSpacing(2)
        layout.addLayout(header)
        layout.addWidget(self.view, 1)

    def set_active(self, active: bool) -> None:
        self.setProperty("active", "true" if active else "false")
        self.style().unpolish(self)
        self.style().polish(self)
