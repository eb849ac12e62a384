"""Menus, the toolbar and keyboard shortcuts of the main window."""

from __future__ import annotations

from pathlib import Path

from PyQt6.QtGui import QAction, QActionGroup, QKeySequence
from PyQt6.QtWidgets import QComboBox, QLabel, QStyle, QToolBar

from hairstudio.gui import files
from hairstudio.gui.commands import push_preset
from hairstudio.resources import sample_cameras
from hairstudio.stages.graph import PRESETS

TOOL_TIPS = {
    "navigate": "Look around: click a photo to turn the 3D view to it, wheel to zoom",
    "hair": "Paint strokes on a photo where there IS hair; the mask updates on release",
    "not_hair": "Paint strokes on a photo where there is NO hair; the mask updates on release",
    "camera": "Fit the reference head (yellow outline) to the photo: drag to move, "
              "Shift+drag to rotate, wheel to scale",
    "direction": "Draw arrows on a photo from hair roots toward the tips",
}
TOOLS = (("navigate", "Navigate", "N"), ("hair", "Hair brush", "B"),
         ("not_hair", "Not-hair brush", "X"), ("camera", "Camera", "C"),
         ("direction", "Direction", "D"))
GUIDE = """<h3>Reconstructing hair in four steps</h3>
<ol>
<li><b>Check the masks.</b> Each photo shows its hair mask in pink. Where it is wrong, pick the
<i>Hair brush</i> (B) or <i>Not-hair brush</i> (X) and paint on the photo; the mask updates
when you release the mouse.</li>
<li><b>Fit the cameras.</b> Pick the <i>Camera</i> tool (C): a yellow outline shows the reference
head. Drag it onto the person's head, Shift+drag to rotate, wheel to scale; the Camera panel
has sliders, including the view direction.</li>
<li><b>Run.</b> Press <i>Run all</i> (F5). The stages turn green as they finish; the synthesis
paints its texture onto the surface as it goes. Any edit re-runs only what depends on it.
Optionally draw <i>Direction</i> arrows (D) from roots to tips where the strands go wrong.</li>
<li><b>Inspect and export.</b> Click a stage to see its result in 3D and, in cyan, projected into
the photos; click a photo's <i>3D</i> button to look from its camera; right-click the 3D
surface to mark that point in every photo. <i>File &gt; Export</i> (Ctrl+E) writes the strands
(.data, .hair, .ply, .obj), the surface, the texture and a report.</li>
</ol>
<p>Ctrl+Z undoes any edit (its results come back at once from the cache), Ctrl+Shift+Z redoes;
Edit &gt; History lists them. Save the project (Ctrl+S) to keep photos, cameras, strokes and
parameters together.</p>"""


def _action(window, text: str, slot, shortcut=None, tip: str = "", icon=None, checkable=False,
            checked: bool = False):
    action = QAction(text, window)
    if shortcut:
        action.setShortcut(QKeySequence(shortcut))
    tip = tip or text
    action.setToolTip(f"{tip} ({QKeySequence(shortcut).toString()})" if shortcut else tip)
    action.setStatusTip(tip)
    if icon is not None:
        action.setIcon(window.style().standardIcon(icon))
    action.setCheckable(checkable)
    action.setChecked(checked)
    if checkable:
        action.toggled.connect(slot)
    else:
        action.triggered.connect(lambda _checked=False: slot())
    window.addAction(action)
    return action


def install(window) -> None:
    """Create the menus and toolbar of ``window``."""
    pixmap = QStyle.StandardPixmap
    bar = window.menuBar()
    menu = bar.addMenu("&File")
    window.open_action = _action(window, "&Open...", lambda: files.open_dialog(window), "Ctrl+O",
                                 "Open a project (.hairstudio) or a cameras.json",
                                 pixmap.SP_DialogOpenButton)
    menu.addAction(window.open_action)
    window.new_action = _action(window, "&New from photos...", lambda: _new_from_photos(window),
                                "Ctrl+N", "A new project from one to four photos, with "
                                "first-guess cameras and hair masks", pixmap.SP_FileIcon)
    menu.insertAction(window.open_action, window.new_action)
    window.recent_menu = menu.addMenu("Open &recent")
    menu.addAction(_action(window, "Open the &sample", lambda: files.open_path(window, sample_cameras()),
                           tip="Open the bundled sample photos"))
    window.save_action = _action(window, "&Save", lambda: files.save(window), "Ctrl+S",
                                 "Save the project", pixmap.SP_DialogSaveButton)
    menu.addAction(window.save_action)
    menu.addAction(_action(window, "Save &as...", lambda: files.save(window, ask=True), "Ctrl+Shift+S"))
    menu.addAction(_action(window, "Save strokes beside cameras.json",
                           lambda: files.save_strokes_beside(window),
                           tip="Write strokes.json next to cameras.json for `hairstudio reconstruct`"))
    menu.addSeparator()
    window.export_action = _action(window, "&Export...", lambda: files.export_dialog(window), "Ctrl+E",
                                   "Write the strands in every format, the surface, texture and report")
    menu.addAction(window.export_action)
    menu.addAction(_action(window, "Save screens&hot...", lambda: files.screenshot_dialog(window),
                           "Ctrl+Shift+P", "Save a picture of the window"))
    menu.addAction(_action(window, "Save 3D &view image...",
                           lambda: files.screenshot_dialog(window, viewport_only=True),
                           tip="Save a picture of the 3D view only"))
    menu.addSeparator()
    menu.addAction(_action(window, "&Quit", window.close, "Ctrl+Q"))

    menu = bar.addMenu("&Edit")
    undo = window.undo_stack.createUndoAction(window, "&Undo")
    undo.setShortcut(QKeySequence("Ctrl+Z"))
    undo.setIcon(window.style().standardIcon(pixmap.SP_ArrowBack))
    redo = window.undo_stack.createRedoAction(window, "&Redo")
    redo.setShortcut(QKeySequence("Ctrl+Shift+Z"))
    redo.setIcon(window.style().standardIcon(pixmap.SP_ArrowForward))
    window.undo_action, window.redo_action = undo, redo
    menu.addAction(undo)
    menu.addAction(redo)
    menu.addSeparator()
    history = window.history_dock.toggleViewAction()
    history.setText("&History")
    menu.addAction(history)

    menu = bar.addMenu("&Tools")
    group = QActionGroup(window)
    window.tool_actions = {}
    for name, label, key in TOOLS:
        action = _action(window, label, lambda checked, n=name: checked and window.set_tool(n), key,
                         TOOL_TIPS[name], checkable=True)
        group.addAction(action)
        menu.addAction(action)
        window.tool_actions[name] = action
    menu.addSeparator()
    menu.addAction(_action(window, "Larger brush", lambda: _brush(window, 2), "]"))
    menu.addAction(_action(window, "Smaller brush", lambda: _brush(window, -2), "["))

    menu = bar.addMenu("&Run")
    window.run_action = _action(window, "Run &all", lambda: window.session.run(), "F5",
                                "Bring every stage up to date", pixmap.SP_MediaPlay)
    window.run_to_action = _action(window, "Run to &selected",
                                   lambda: window.session.run(window.session.selected), "F6",
                                   "Bring the selected stage up to date", pixmap.SP_MediaSeekForward)
    window.cancel_action = _action(window, "&Cancel", lambda: window.session.cancel(), "Esc",
                                   "Stop the running work", pixmap.SP_MediaStop)
    auto = _action(window, "Re-run after &edits", lambda on: setattr(window.session, "auto_run", on),
                   tip="After an edit, re-run what depends on it", checkable=True, checked=True)
    follow = _action(window, "&Follow the run", lambda on: setattr(window.session, "follow_run", on),
                     tip="Show each stage's result as it runs", checkable=True, checked=True)
    for action in (window.run_action, window.run_to_action, window.cancel_action, None, auto, follow):
        menu.addSeparator() if action is None else menu.addAction(action)

    menu = bar.addMenu("&View")
    masks = _action(window, "Hair &masks in photos", lambda on: window.photos.set_visibility(masks=on),
                    "M", "Show each photo's hair mask (pink)", checkable=True, checked=True)
    results = _action(window, "&Results in photos", lambda on: window.photos.set_visibility(results=on),
                      "R", "Show the selected stage's result projected into the photos (cyan)",
                      checkable=True, checked=True)
    head = _action(window, "&Head in 3D", lambda on: window.viewport.set_head_visible(on), "H",
                   "Show the reference head in the 3D view", checkable=True, checked=True)
    window.hair_shading_action = _action(
        window, "Hair &shading", window.set_hair_shading, "L",
        "Light the strands as hair (Kajiya-Kay, self-shadowed, anti-aliased); off: the flat "
        "per-strand shades for inspection", checkable=True,
        checked=window.state.hair_shading())
    for action in (masks, results, head, window.hair_shading_action):
        menu.addAction(action)
    menu.addSeparator()
    window.turntable_action = _action(window, "&Turntable", window.set_turntable, "T",
                                      "Turn the 3D view once around the head (36 steps); "
                                      "again to stop", checkable=True)
    menu.addAction(window.turntable_action)
    menu.addAction(_action(window, "Save t&urntable...", lambda: files.turntable_dialog(window),
                           tip="Write the shown strands' turntable as a GIF or MP4 (what "
                               "`hairstudio render --turntable` writes)"))
    menu.addSeparator()
    for index, name in enumerate(("front", "back", "left", "right")):
        menu.addAction(_action(window, f"Look from {name}", lambda n=name: _look(window, n),
                               str(index + 1), f"Turn the 3D view to the {name} camera"))
    menu.addAction(_action(window, "Reset 3D view", lambda: window.viewport.reset_view(), "0"))
    menu.addSeparator()
    for dock in (window.pipeline_dock, window.camera_dock, window.log_dock):
        menu.addAction(dock.toggleViewAction())

    menu = bar.addMenu("&Help")
    menu.addAction(_action(window, "&Getting started", lambda: window.ask(
        "info", "Getting started", GUIDE), "F1", "How to reconstruct hair with hairstudio"))

    toolbar = QToolBar("Main", window)
    toolbar.setObjectName("main toolbar")
    toolbar.setMovable(False)
    window.addToolBar(toolbar)
    for action in (window.open_action, window.save_action, None, undo, redo, None):
        toolbar.addSeparator() if action is None else toolbar.addAction(action)
    toolbar.addWidget(QLabel(" Tool: "))
    for name, _, _ in TOOLS:
        toolbar.addAction(window.tool_actions[name])
    toolbar.addSeparator()
    for action in (window.run_action, window.run_to_action, window.cancel_action):
        toolbar.addAction(action)
    toolbar.addWidget(QLabel("  Preset: "))
    window.preset_box = QComboBox()
    window.preset_box.addItems(list(PRESETS))
    window.preset_box.setToolTip("preview: small sizes for interactive work; full: the paper's sizes")
    window.preset_box.currentTextChanged.connect(
        lambda text: push_preset(window.undo_stack, window.session, text))
    toolbar.addWidget(window.preset_box)
    toolbar.addSeparator()
    toolbar.addAction(window.export_action)


def _new_from_photos(window) -> None:
    from hairstudio.gui import new_project_dialog

    new_project_dialog.start(window)


def _brush(window, step: int) -> None:
    import dataclasses

    params = window.session.params("segment")
    width = max(1, params.stroke_width + step)
    window.edit_params("segment", dataclasses.replace(params, stroke_width=width),
                       f"brush width {width}", ("brush",))


def _look(window, name: str) -> None:
    if name in window.session.view_names:
        window.choose_view(name)


def update_recent(window) -> None:
    """Fill File > Open recent and keep the preset box in step with the session."""
    window.recent_menu.clear()
    recent = window.state.recent()
    for path in recent:
        action = window.recent_menu.addAction(Path(path).name)
        action.setToolTip(path)
        action.triggered.connect(lambda _c=False, p=path: files.open_path(window, p))
    window.recent_menu.setEnabled(bool(recent))
    sync_preset(window)


def sync_preset(window) -> None:
    """Show the session's preset (an undo may have changed it)."""
    if window.preset_box.currentText() != window.session.preset:
        window.preset_box.blockSignals(True)
        window.preset_box.setCurrentText(window.session.preset)
        window.preset_box.blockSignals(False)
    window._update_title()
