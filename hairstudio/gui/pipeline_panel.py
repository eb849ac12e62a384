"""The pipeline panel: the stages in order with their state, Run / Run to here / Cancel, and
the selected stage's parameters."""

from __future__ import annotations

from PyQt6.QtCore import QTimer, Qt
from PyQt6.QtWidgets import (QHBoxLayout, QLabel, QListWidget, QListWidgetItem, QProgressBar,
                             QPushButton, QScrollArea, QSplitter, QVBoxLayout, QWidget)

from hairstudio.gui.params_form import ParamsForm
from hairstudio.gui.node_state import stage_title
from hairstudio.gui.theme import STATE_COLOURS


class StageRow(QWidget):
    """One stage: a state dot, its name and paper section, its state, a progress bar."""

    def __init__(self, node: str, parent=None):
        super().__init__(parent)
        title, section, what = stage_title(node)
        self.dot = QLabel("\u25cf")
        self.name = QLabel(f"{title}")
        self.name.setObjectName("title")
        self.section = QLabel(f"{section}")
        self.section.setObjectName("muted")
        self.state = QLabel()
        self.state.setObjectName("muted")
        self.state.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        self.state.setMinimumWidth(118)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1000)
        self.progress.setTextVisible(False)
        self.progress.setFixedWidth(70)
        self.progress.hide()
        layout = QHBoxLayout(self)
        layout.setContentsMargins(6, 3, 6, 3)
        layout.addWidget(self.dot)
        layout.addWidget(self.name)
        layout.addWidget(self.section)
        layout.addStretch(1)
        layout.addWidget(self.progress)
        layout.addWidget(self.state)
        self.setToolTip(f"{title} (paper Sec. {section}): {what}")

    def show_state(self, state) -> None:
        if state == getattr(self, "_shown", None):
            return  # restyling a label is costly; most updates change one row
        previous = getattr(self, "_shown", None)
        self._shown = state
        if previous is None or previous.status != state.status:
            self.dot.setStyleSheet(f"color: {STATE_COLOURS[state.status]};")
        self.state.setText(state.label)
        tip = state.message if state.status in ("failed", "running") else ""
        self.state.setToolTip(tip)
        running = state.status == "running"
        self.progress.setVisible(running)
        if running:
            self.progress.setValue(int(1000 * state.fraction))


class PipelinePanel(QWidget):
    """Stages, run buttons and the params form of a session.

    Attributes
    ----------
    run_all, run_to, cancel : QPushButton
    form : ParamsForm
    """

    def __init__(self, session, parent=None):
        super().__init__(parent)
        self.session = session
        self.list = QListWidget()
        self.list.setToolTip("The stages in order; select one to see its result and parameters")
        self.rows: dict[str, StageRow] = {}
        for node in session.nodes:
            item = QListWidgetItem(self.list)
            item.setData(Qt.ItemDataRole.UserRole, node)
            row = StageRow(node)
            item.setSizeHint(row.sizeHint())
            self.list.setItemWidget(item, row)
            self.rows[node] = row
        self.list.currentRowChanged.connect(self._on_row)
        self.run_all = QPushButton("Run all")
        self.run_all.setObjectName("primary")
        self.run_all.setToolTip("Bring every stage up to date (F5)")
        self.run_to = QPushButton("Run to here")
        self.run_to.setToolTip("Bring the selected stage and what it needs up to date (F6)")
        self.cancel = QPushButton("Cancel")
        self.cancel.setToolTip("Stop the running work (Esc)")
        self.run_all.clicked.connect(lambda: session.run())
        self.run_to.clicked.connect(lambda: session.run(session.selected))
        self.cancel.clicked.connect(session.cancel)
        buttons = QHBoxLayout()
        buttons.addWidget(self.run_all)
        buttons.addWidget(self.run_to)
        buttons.addWidget(self.cancel)
        top = QWidget()
        top_layout = QVBoxLayout(top)
        top_layout.setContentsMargins(0, 0, 0, 0)
        top_layout.addWidget(self.list, 1)
        top_layout.addLayout(buttons)
        self.form = ParamsForm(session)
        scroll = QScrollArea()
        scroll.setWidgetResizable(True)
        scroll.setWidget(self.form)
        splitter = QSplitter(Qt.Orientation.Vertical)
        splitter.addWidget(top)
        splitter.addWidget(scroll)
        splitter.setSizes([420, 360])
        layout = QVBoxLayout(self)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(splitter)
        # Progress arrives many times a second: redraw the rows at most every 80 ms.
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(80)
        self._timer.timeout.connect(self.update_states)
        session.states_changed.connect(self._schedule)
        session.selection_changed.connect(self._select_row)
        self._select_row(session.selected)
        self.update_states()

    def _schedule(self) -> None:
        if not self._timer.isActive():
            self._timer.start()

    def update_states(self) -> None:
        for node, row in self.rows.items():
            row.show_state(self.session.state(node))
        self.cancel.setEnabled(self.session.busy)

    def _on_row(self, index: int) -> None:
        if index >= 0:
            self.session.select(self.session.nodes[index])

    def _select_row(self, node: str) -> None:
        index = self.session.nodes.index(node)
        if self.list.currentRow() != index:
            self.list.blockSignals(True)
            self.list.setCurrentRow(index)
            self.list.blockSignals(False)
