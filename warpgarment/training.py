"""What the two trainers (``isp.train``, ``deform.train``) share: checkpoints written atomically
and the training-curve picture."""

from __future__ import annotations

from pathlib import Path


def save_checkpoint(path, state: dict) -> None:
    """``torch.save`` of ``state`` at ``path`` (its folder made), atomically: a run killed while
    writing leaves the previous checkpoint."""
    import torch

    from .io import atomic_path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def plot_curves(path, title: str, epochs: list, curves: dict, *,
                restart: int | None = None) -> None:
    """A PNG (atomically) of training curves against the epoch on a log scale: ``curves`` maps
    each curve's label to its values, one per entry of ``epochs``; ``restart``: the epoch after
    which a warm restart began (a dotted line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_path

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    if restart:
        ax.axvline(restart + 0.5, color="grey", linestyle=":", label="warm restart")
    for label, values in curves.items():
        ax.semilogy(epochs, values, label=label)
    ax.set_xlabel("epoch")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
