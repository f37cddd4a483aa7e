"""The progress of a sweep: points done, failed and remaining, and an ETA (a tqdm bar on a terminal)."""

from __future__ import annotations

import sys
import time


class Progress:
    """Counts the points of a sweep; draws a tqdm bar when ``stream`` is a terminal.

    ``skipped`` points were done by an earlier run into the same DIR: they count as done
    for the bar, not for the rate or the ETA.
    """

    def __init__(self, total: int, skipped: int = 0, stream=None, bar: bool | None = None):
        self.total = total
        self.skipped = skipped
        self.ok = 0
        self.failed = 0
        self.start_s = time.perf_counter()
        stream = sys.stderr if stream is None else stream
        if bar is None:
            bar = hasattr(stream, 'isatty') and stream.isatty()
        self._bar = None
        if bar:
            from tqdm import tqdm
            self._bar = tqdm(total=total, initial=skipped, unit='pt', desc='sweep', file=stream,
                             dynamic_ncols=True, smoothing=0.1)
            self._bar.set_postfix_str(self._postfix(), refresh=False)

    @property
    def done(self) -> int:
        return self.skipped + self.ok + self.failed

    @property
    def remaining(self) -> int:
        return self.total - self.done

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.start_s

    def eta_s(self) -> float:
        """Seconds left at the rate of this run so far; inf before the first point."""
        ran = self.ok + self.failed
        return self.remaining * self.elapsed_s / ran if ran else float('inf')

    def _postfix(self) -> str:
        return f'failed {self.failed}, remaining {self.remaining}'

    def update(self, ok: int, failed: int) -> None:
        self.ok += ok
        self.failed += failed
        if self._bar is not None:
            self._bar.set_postfix_str(self._postfix(), refresh=False)
            self._bar.update(ok + failed)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
