"""The plant's run status file (run_status_file), written off the physics' thread.

Creating and renaming a file waits for the filesystem's journal, and on a loaded machine whose
disk is busy with other processes' fsyncs (a recorder's bag, other tests) that wait lasted
seconds: written from the physics timer, it froze the plant's physics for 2.7 s of a wall-clock
run, which then caught up in a burst and threw the arm. Here a thread writes the newest status
handed to it, whole or not at all (a temporary file renamed over the old one: readers poll it);
statuses handed over while it writes are superseded, not queued.
"""
from __future__ import annotations

import json
import os
import threading


class StatusFile:
    """`put(status)` hands the newest status (a JSON-able dict) to the writer thread and
    returns at once; `close()` writes the last one handed over and ends the thread."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.writes = 0
        self.error: OSError | None = None  # the last write's failure, if it failed
        self._pending: dict | None = None
        self._closed = False
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._run, name='status_file', daemon=True)
        self._thread.start()

    def put(self, status: dict) -> None:
        with self._cond:
            self._pending = status
            self._cond.notify()

    def close(self, timeout: float = 10.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._closed:
                    self._cond.wait()
                status, self._pending = self._pending, None
                closed = self._closed
            if status is not None:
                self._write(status)
            if closed and status is None:
                return

    def _write(self, status: dict) -> None:
        tmp = self.path + '.tmp'
        try:
            with open(tmp, 'w') as f:
                json.dump(status, f, indent=2)
            os.replace(tmp, self.path)
        except OSError as exc:
            self.error = exc
        else:
            self.writes, self.error = self.writes + 1, None
