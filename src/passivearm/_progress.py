"""Progress lines on stderr for work that takes more than a couple of seconds.

One convention for every command (``passivearm excite``, ``animate``, ``crosscheck``,
``goto``, ``python -m passivearm.motion.bench``, ``python -m benchmarks``):

- on by default, on **stderr** (stdout keeps the results a script reads);
- on a terminal, one line rewritten in place (``\\r``) at most every :data:`REDRAW` s;
- not on a terminal (a log, a pipe, CI), one line when the work starts, one per tenth done
  (every :data:`GAP` s for work of unknown size) and one at the end, so a log shows that the
  work moves without filling up;
- ``--quiet`` (``enabled=False``) prints nothing.

``Progress(what, total, unit)``: ``step(k=1, note="")`` after each unit of work (or
``update(done)``: simulated seconds, say), ``close()`` (or a ``with`` block) at the end.
``total=None`` for work of unknown size: the line then counts units and seconds.
``defer=True`` writes the first line at the first step, not at once (so work that fails
before it starts, on bad input, leaves only its one error line). ``heartbeat=True`` rewrites
the line (off a terminal: writes it again) whenever :data:`GAP`
s pass without one, for steps that run long. Outside the layers (standard library only),
like ``_optional``.
"""

from __future__ import annotations

import sys
import threading
import time

#: s: the in-place line of a terminal is redrawn at most this often
REDRAW = 0.2
#: s: off a terminal, work of unknown size prints a line this often
GAP = 2.0


class Progress:
    """A progress line over ``total`` units of ``unit`` (module doc)."""

    def __init__(self, what: str, total: float | None, unit: str, *, enabled: bool = True,
                 stream=None, tty: bool | None = None, heartbeat: bool = False,
                 defer: bool = False):
        self.what, self.total, self.unit = what, total, unit
        self.enabled = bool(enabled)
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            try:
                tty = bool(self.stream.isatty())
            except (AttributeError, ValueError):
                tty = False
        self.tty = tty
        self.done = 0.0
        self.note = ""
        self.t0 = time.perf_counter()
        self._drawn = -1.0
        self._tenth = -1
        self._closed = False
        self._written: tuple[float, str] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._started = False
        if not defer:
            self._write(force=True)
        self._beat = None
        if heartbeat and self.enabled:  # a line (or a redraw) after GAP s without one
            self._beat = threading.Thread(target=self._heartbeat, daemon=True)
            self._beat.start()

    def _heartbeat(self):
        while not self._stop.wait(REDRAW if self.tty else GAP / 4):
            if time.perf_counter() - self._drawn >= (REDRAW if self.tty else GAP):
                self._write(force=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def step(self, k: float = 1, note: str = "") -> None:
        """``k`` more units done; ``note`` (for example the case that just ran) is shown."""
        self.update(self.done + k, note)

    def update(self, done: float, note: str = "") -> None:
        """``done`` units done in all (simulated seconds, frames, ...)."""
        self.done = done
        self.note = note
        self._write()

    def close(self) -> None:
        """The last line (the count and the time), and a newline on a terminal; nothing
        more off a terminal when the last line written already says it."""
        self._stop.set()
        if self._beat is not None:
            self._beat.join()
        if not self.enabled or self._closed:
            return
        self._closed = True
        if not self._started or (not self.tty and self._written == (self.done, self.note)):
            return  # nothing shown (a deferred line whose work failed first), or all said
        self._write(force=True, last=True)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        if self.total:
            frac = min(self.done / self.total, 1.0)
            bar = "#" * int(frac * 20)
            count = f"[{bar:<20}] {_num(self.done)}/{_num(self.total)} {self.unit}"
        else:
            count = f"{_num(self.done)} {self.unit}"
        note = f"  {self.note}" if self.note else ""
        return f"{self.what} {count} {el:6.1f} s{note}"

    def _write(self, force: bool = False, last: bool = False) -> None:
        if not self.enabled:
            return
        with self._lock:
            self._write_locked(force, last)

    def _write_locked(self, force: bool, last: bool) -> None:
        if not self._started:  # the first line (at once, or at the first step if deferred)
            self._started = force = True
        now = time.perf_counter()
        if self.tty:
            if not (force or now - self._drawn >= REDRAW):
                return
            text, end = "\r" + self.line() + "\033[K", "\n" if last else ""
        else:
            tenth = int(10 * self.done / self.total) if self.total else -1
            if not (force or (self.total and tenth != self._tenth)
                    or (not self.total and now - self._drawn >= GAP)):
                return
            self._tenth = tenth
            text, end = self.line(), "\n"
        self._drawn = now
        self._written = (self.done, self.note)
        try:
            print(text, end=end, file=self.stream, flush=True)
        except (OSError, ValueError):  # a closed or broken stderr: progress is not essential
            self.enabled = False


def _num(v: float) -> str:
    """A count as a whole number, or a time with one decimal."""
    return str(int(v)) if float(v).is_integer() else f"{v:.1f}"
