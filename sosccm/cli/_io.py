"""Small I/O helpers of the command line: progress lines and the solver log."""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any, TextIO

__all__ = ["Progress", "emit", "stdout_to_stderr", "solver_iterations", "CLARABEL_ITERATION"]

#: An iteration line of Clarabel's verbose log: iteration, primal and dual
#: cost, gap, primal and dual residual (then k/t, mu, step).
CLARABEL_ITERATION = re.compile(
    r"^\s*(\d+)\s+([-+]?[\d.]+e[-+]\d+)\s+([-+]?[\d.]+e[-+]\d+)\s+([\d.]+e[-+]\d+)"
    r"\s+([\d.]+e[-+]\d+)\s+([\d.]+e[-+]\d+)"
)


class Progress:
    """Progress on stderr, shown only to a person watching: one line per phase.

    Each call starts a phase; when the next one starts (or :meth:`close` is
    called) the line of the previous phase is completed with its elapsed
    time (without `live` it is printed when the phase starts, and again with
    its time when it ends). With `live`, the current phase's line is redrawn in place with
    the time elapsed so far (about four times a second, from a daemon
    thread: the solvers release the interpreter while they work), so a
    20-second solve shows a running clock instead of nothing.

    Parameters
    ----------
    enabled : bool
        Print at all; the CLI passes ``stderr.isatty() and not --quiet`` so
        logs and pipes stay clean.
    live : bool, optional
        Redraw the current line in place with a timer; default `enabled`.
        The CLI turns it off with ``--solver-log`` (the solver's own lines
        would be overwritten).
    stream : file, optional
        Where to write; default ``sys.stderr`` at the time of each write.
    """

    #: Seconds between redraws of the live line.
    INTERVAL = 0.25

    def __init__(self, enabled: bool, live: bool | None = None, stream: TextIO | None = None):
        self.enabled = enabled
        self.live = enabled if live is None else bool(live and enabled)
        self._stream = stream
        self._lock = threading.Lock()
        self._phase: tuple[str, float] | None = None
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self._drawn = False  # whether an unfinished live line is on the screen
        self._detail = ""  # shown after the clock of the live line (solver iterations)
        self.started = time.perf_counter()

    @property
    def stream(self) -> TextIO:
        """The stream written to."""
        return self._stream or sys.stderr

    def __call__(self, message: str) -> None:
        """Start a phase: complete the previous phase's line and show `message`."""
        if not self.enabled:
            return
        with self._lock:
            self._finish()
            self._phase = (message, time.perf_counter())
            self._detail = ""
            if self.live:
                self._draw()
            else:  # said when it starts, and again with its time when it ends
                self._write(f"sosccm: {message}\n")
        if self.live and self._thread is None:
            self._thread = threading.Thread(target=self._tick, name="sosccm-progress", daemon=True)
            self._thread.start()

    def note(self, message: str) -> None:
        """Print a line inside the current phase (e.g. a row of a search's step table)."""
        if not self.enabled:
            return
        with self._lock:
            self._clear()
            self._write(f"sosccm: {message}\n")
            if self.live and self._phase is not None:
                self._draw()

    def detail(self, text: str) -> None:
        """Show `text` after the clock of the live line (until the next phase)."""
        if self.live:
            with self._lock:
                self._detail = text

    def close(self) -> None:
        """Complete the current phase's line and stop the timer (idempotent)."""
        if not self.enabled:
            return
        with self._lock:
            self._finish()
            thread, self._thread = self._thread, None
        if thread is not None:
            self._wake.set()
            thread.join(timeout=1.0)
            self._wake.clear()

    # -- pieces (called with the lock held) ----------------------------------

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def _clear(self) -> None:
        if self._drawn:
            self._write("\r\x1b[K")  # back to the start of the line, erase it
            self._drawn = False

    def _draw(self) -> None:
        message, start = self._phase
        self._clear()
        detail = f"  [{self._detail}]" if self._detail else ""
        self._write(f"sosccm: {message} ... {time.perf_counter() - start:.1f} s{detail}")
        self._drawn = True

    def _finish(self) -> None:
        if self._phase is None:
            return
        message, start = self._phase
        self._phase = None
        self._clear()
        self._write(f"sosccm: {message} ({time.perf_counter() - start:.1f} s)\n")

    def _tick(self) -> None:
        while not self._wake.wait(self.INTERVAL):
            with self._lock:
                if self._thread is None:
                    return
                if self._phase is not None:
                    self._draw()


@contextlib.contextmanager
def stdout_to_stderr(enabled: bool) -> Iterator[None]:
    """Send file descriptor 1 to stderr while the block runs.

    The solver log is printed by native code straight to fd 1; without this
    it would be mixed into ``--json`` output on stdout.
    """
    if not enabled:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


@contextlib.contextmanager
def solver_iterations(progress: Progress) -> Iterator[None]:
    """Feed Clarabel's verbose log, printed by native code to fd 1, to the live line.

    While the block runs, file descriptor 1 is a pipe read by a thread: each
    iteration line becomes ``solve k, iteration i: gap g, residuals p / d``
    on the live line (``Progress.detail``), and nothing reaches stdout (so
    ``--json`` stays clean). Use it only with the solver's ``verbose``
    setting on and a live `progress`.
    """
    sys.stdout.flush()
    read_end, write_end = os.pipe()
    saved = os.dup(1)
    solves = [0]

    def reader() -> None:
        with os.fdopen(read_end, "r", encoding="utf-8", errors="replace") as stream:
            for line in stream:
                if "Clarabel.rs" in line:
                    solves[0] += 1
                match = CLARABEL_ITERATION.match(line)
                if match:
                    it, _, _, gap, pres, dres = match.groups()
                    progress.detail(
                        f"solve {max(solves[0], 1)}, iteration {it}: gap {gap}, "
                        f"residuals {pres} / {dres}"
                    )

    thread = threading.Thread(target=reader, name="sosccm-solver-log", daemon=True)
    thread.start()
    try:
        os.dup2(write_end, 1)
        os.close(write_end)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)  # closes the pipe's last write end: the reader ends
        os.close(saved)
        thread.join(timeout=5.0)


def emit(args: Any, summary: dict[str, Any], text: str, progress: Progress | None = None) -> None:
    """Print a command's summary: ``--json`` on stdout (the text then on stderr), else the text.

    ``--quiet`` drops the text; a live progress line is ended first.
    """
    if progress is not None:
        progress.close()  # the live line ends before the summary starts
    if args.json:
        json.dump(summary, sys.stdout, indent=1, default=str)
        sys.stdout.write("\n")
        if not args.quiet:
            print(text, file=sys.stderr)
    elif not args.quiet:
        print(text)
