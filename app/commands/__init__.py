"""One module per ``softgrasp`` sub-command; see :mod:`app.cli`."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def count_bar(desc: str, quiet: bool = False) -> Iterator[Callable[[int, int], None]]:
    """A tqdm bar driven by ``progress(done, total)`` callbacks; nothing shown when ``quiet``."""
    from tqdm import tqdm

    bar = None if quiet else tqdm(desc=desc, unit="pair", leave=False)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.n = done
            bar.refresh()

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()
