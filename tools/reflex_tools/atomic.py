"""Output files that are either complete or absent: written to a temporary file in the same
directory and renamed over the target (os.replace is atomic within a file system), so an error or a
kill half-way never leaves a half-written summary, figure or thresholds file behind."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path):
    """Yields a temporary path next to `path`; renamed to `path` when the block succeeds, removed
    when it raises."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path, text: str):
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def save_figure(fig, path, **kw):
    """fig.savefig(path) through a temporary file (the format is taken from path's suffix)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kw)


def finish_figure(fig, path, dpi: int = 110) -> Path:
    """A matplotlib figure's last step: tight layout, saved whole or not at all, closed even when
    saving fails. Returns path."""
    import matplotlib.pyplot as plt

    try:
        fig.tight_layout()
        save_figure(fig, path, dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)
