"""A one-line progress bar on stderr for runs of many problems: drawn on a terminal only."""

from __future__ import annotations

import sys
import time

WIDTH = 30  # characters of the bar itself


class Progress:
    """``advance(stdout_lines, stderr_lines, failed)`` once per finished problem: prints the
    lines (above the bar, which is redrawn) and moves the bar. Nothing is drawn when stderr is
    not a terminal, or for ``total`` 0; the lines are printed all the same."""

    def __init__(self, total: int, stream=None):
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream or sys.stderr
        self.drawn = total > 0 and self.stream.isatty()
        self.clock = time.monotonic()

    def __enter__(self) -> "Progress":
        self._draw()
        return self

    def __exit__(self, *exc) -> None:
        if self.drawn:
            self.stream.write("\r\033[K")  # leave the terminal as it was
            self.stream.flush()

    def advance(self, stdout_lines: list[str], stderr_lines: list[str], failed: int) -> None:
        self.done, self.failed = self.done + 1, failed
        if self.drawn:
            self.stream.write("\r\033[K")
            self.stream.flush()
        for line in stdout_lines:
            print(line, flush=True)
        for line in stderr_lines:
            print(line, file=sys.stderr, flush=True)
        self._draw()

    def _draw(self) -> None:
        if not self.drawn:
            return
        elapsed = time.monotonic() - self.clock
        filled = WIDTH * self.done // self.total
        left = f", ~{elapsed / self.done * (self.total - self.done):.0f} s left" if self.done else ""
        self.stream.write(f"\r[{'#' * filled}{'.' * (WIDTH - filled)}] {self.done}/{self.total} "
                          f"problems, {self.failed} failed, {elapsed:.0f} s{left}")
        self.stream.flush()
