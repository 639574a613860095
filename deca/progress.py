"""Progress bars (tqdm) on stderr, silent under --json or when stderr is not a terminal."""
from __future__ import annotations

import sys


def bar(total, desc, enabled=True):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, disable=not enabled or not sys.stderr.isatty(),
                file=sys.stderr, leave=False, unit="step")


def callback(pbar):
    """An (done, total) progress callback updating a tqdm bar."""
    def update(done, total):
        pbar.total = total
        pbar.n = done
        pbar.refresh()
    return update
