"""How far a long study step is: a progress bar on a terminal; elsewhere (stderr to a file, a job in the
background) a log line every tenth of the jobs, rounded down, and at the last, so it never runs silent."""
from __future__ import annotations

import logging
import sys

from tqdm import tqdm


class JobsProgress:
    def __init__(self, total: int, desc: str, unit: str, log: logging.Logger):
        self.total, self.desc, self.log, self.done = total, desc, log, 0
        self.every = max(1, total // 10)
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty())

    def update(self) -> None:
        self.done += 1
        self.bar.update(1)
        if self.bar.disable and (self.done % self.every == 0 or self.done == self.total):
            self.log.info("%s: %d of %d done", self.desc, self.done, self.total)

    def close(self) -> None:
        self.bar.close()
