"""Shared helpers of the picture scripts in docs/: their common flags and writing a figure."""

from __future__ import annotations

import argparse
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def pictures_parser(doc: str) -> argparse.ArgumentParser:
    """A parser for the pictures of a trained model: --category, --data (a synth folder),
    --weights (default: the shipped ones), --count (samples drawn) and --out (a folder)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--category", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--weights", default=None)
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--out", default=str(DOCS))
    return ap


def save_figure(fig, path, *, dpi: float | None = None) -> None:
    """Write a matplotlib figure as a PNG, atomically (a temporary name moved into place), close
    it and say where it went."""
    import matplotlib.pyplot as plt

    from warpgarment.io import atomic_path

    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    plt.close(fig)
    print(f"wrote {path}")
