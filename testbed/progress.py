"""Progress of long commands: a tqdm bar when stderr is a terminal, plain lines otherwise.

    prog = Progress("regress", total=15, unit="run")
    run_something(progress=prog.step, echo=prog.write)     # step(done, total, label)
    prog.close()

On a terminal the bar is redrawn in place on stderr and :meth:`write` prints above it (so
result lines do not tear the bar). Elsewhere (a pipe, a CI log, a file) every :meth:`step`
prints one line ``<desc> [done/total] label`` on stderr (with ``min_fraction``, only when
another ``min_fraction`` of the total is done, and always at the end), and :meth:`write` is a plain print to stdout.
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    def __init__(self, desc: str, total: int | None = None, *, unit: str = "it", min_fraction: float = 0.0,
                 stream: TextIO | None = None, force_tty: bool | None = None) -> None:
        self.desc = desc
        self.total = total
        self.unit = unit
        self.min_fraction = float(min_fraction)
        self.stream = stream if stream is not None else sys.stderr
        tty = self.stream.isatty() if force_tty is None else force_tty
        self.done = 0
        self._last_line = 0
        self.bar = None
        if tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, dynamic_ncols=True, leave=True)

    @property
    def is_bar(self) -> bool:
        return self.bar is not None

    def step(self, done: int, total: int | None = None, label: str = "") -> None:
        """``done`` of ``total`` units finished (``label``: what finished last)."""
        if total is not None and total != self.total:
            self.total = total
            if self.bar is not None:
                self.bar.total = total
                self.bar.refresh()
        delta = done - self.done
        self.done = done
        if self.bar is not None:
            if label:
                self.bar.set_postfix_str(label, refresh=False)
            self.bar.update(delta)
            return
        tot = self.total or 0
        if tot and done < tot and self.min_fraction > 0:
            bucket = int(done / tot / self.min_fraction + 1e-9)
            if bucket <= self._last_line:
                return
            self._last_line = bucket
        count = f"[{done}/{tot}]" if tot else f"[{done}]"
        print(f"{self.desc} {count} {label}".rstrip(), file=self.stream, flush=True)

    def update(self, n: int = 1, label: str = "") -> None:
        self.step(self.done + n, None, label)

    def write(self, msg: str = "") -> None:
        """A result line (stdout), above the bar on a terminal."""
        if self.bar is not None:
            self.bar.write(str(msg), file=sys.stdout)
        else:
            print(msg, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
