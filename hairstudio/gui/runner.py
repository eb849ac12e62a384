"""The bridge between sessions and the engine process: a QThread that forwards messages.

The bridge thread owns all pipe I/O with the worker process (:class:`EngineClient`); what the
worker reports — StageEvents, results, the end of a run — comes back through a Qt signal, so
the session handles it on the GUI thread. Cancelling sets the worker's ``should_stop`` flag;
the client kills and restarts the worker when a stage does not stop within its grace time.
"""

from __future__ import annotations

from PyQt6.QtCore import QObject, QThread, pyqtSignal
from PyQt6.QtWidgets import QApplication

from hairstudio.gui.engine import EngineClient, RunRequest


class _Bridge(QThread):
    arrived = pyqtSignal(object)

    def __init__(self, client: EngineClient):
        super().__init__()
        self.client = client

    def run(self) -> None:
        while not self.isInterruptionRequested():
            try:
                messages = self.client.pump(0.02)
            except Exception as error:  # noqa: BLE001 - a dead bridge would leave every window waiting
                messages = self.client.recover(f"the engine failed ({type(error).__name__}: "
                                               f"{error}); restarted it")
            for message in messages:
                self.arrived.emit(message)
        self.client.close()


class Runner(QObject):
    """Runs sessions' requests in a worker process; messages arrive on the GUI thread.

    Parameters
    ----------
    grace : float, default: 0.25
        Seconds a stage gets to honour a cancel before its process is restarted.
    """

    _shared: "Runner | None" = None

    def __init__(self, grace: float = 0.25):
        super().__init__()
        self.client = EngineClient(grace)
        self._owners: dict[int, object] = {}
        self._last_owner = None
        self._bridge = _Bridge(self.client)
        self._bridge.arrived.connect(self._dispatch)
        self._bridge.start()

    @classmethod
    def shared(cls) -> "Runner":
        """One runner (one worker process) for every window of this process."""
        if cls._shared is None:
            cls._shared = cls()
            app = QApplication.instance()
            if app is not None:
                app.aboutToQuit.connect(cls.close_shared)
        return cls._shared

    @classmethod
    def close_shared(cls) -> None:
        if cls._shared is not None:
            cls._shared.close()
            cls._shared = None

    @property
    def worker_keys(self) -> set:
        return self.client.worker_keys

    @property
    def restarts(self) -> int:
        return self.client.restarts

    def set_sources(self, session, capture, head, use_database: bool = True) -> None:
        self._last_owner = session
        self.client.post(("sources", capture, head, use_database))

    def submit(self, session, request: RunRequest) -> None:
        self._owners[request.run_id] = session
        self._last_owner = session
        self.client.post(("run", request))

    def cancel(self, run_id: int) -> None:
        self.client.cancel(run_id)

    def forget(self, session) -> None:
        """A closed session gets no more messages."""
        self._owners = {k: v for k, v in self._owners.items() if v is not session}
        if self._last_owner is session:
            self._last_owner = None

    def _dispatch(self, message) -> None:
        kind = message[0]
        if kind in ("sources", "log", "error"):
            owner = self._last_owner
        else:
            owner = self._owners.get(message[1])
            if kind == "done":
                self._owners.pop(message[1], None)
        if owner is not None:
            owner.on_message(message)

    def close(self) -> None:
        self._bridge.requestInterruption()
        self._bridge.wait(5000)
