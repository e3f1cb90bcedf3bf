"""PNG plots of demos against generated trajectories (plane projections and time series, as the thesis'
Figures 5.1 to 5.5), with matplotlib's Agg backend."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bt_runtime.util.fileio import atomic_open  # noqa: E402

from .demos import Demo  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

PLANES = (("x", "y", 0, 1), ("x", "z", 0, 2), ("y", "z", 1, 2))


def _save(fig, path: Path) -> None:
    """Atomic PNG write."""
    try:
        with atomic_open(path, "wb") as f:
            fig.savefig(f, format="png", dpi=90)
    finally:
        plt.close(fig)


def plot_method(skill: str, method: str, references: list[Demo], generated: list[Trajectory],
                out_dir: Path) -> list[Path]:
    """Two PNGs for one method: plane projections and time series of each dimension; demos in grey,
    generated trajectories in colour (fold i generated against held-out demo i)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pose = references[0].pose
    colours = plt.cm.tab10(np.arange(len(generated)) % 10)
    written = []
    if pose:
        fig, axes = plt.subplots(1, 3, figsize=(12, 4))
        for ax, (a, b, i, j) in zip(axes, PLANES, strict=True):
            for ref, gen, c in zip(references, generated, colours, strict=True):
                ax.plot(ref.y[:, i], ref.y[:, j], color="0.6", lw=2)
                ax.plot(gen.y[:, i], gen.y[:, j], color=c, lw=1)
            ax.set(xlabel=f"{a} (m)", ylabel=f"{b} (m)", title=f"{a}{b} plane")
            ax.axis("equal")
        fig.suptitle(f"{skill}: {method} (colour) vs demos (grey)")
        fig.tight_layout()
        path = out_dir / f"{skill}_{method}_planes.png"
        _save(fig, path)
        written.append(path)
    names = ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"] if pose else [f"y{k}" for k in range(references[0].dim)]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.6 * len(names)), sharex=True, squeeze=False)
    for k, (ax, name) in enumerate(zip(axes[:, 0], names, strict=True)):
        for ref, gen, c in zip(references, generated, colours, strict=True):
            ax.plot(ref.t - ref.t[0], ref.y[:, k], color="0.6", lw=2)
            ax.plot(gen.t, gen.y[:, k], color=c, lw=1)
        ax.set_ylabel(name)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{skill}: {method} time series")
    fig.tight_layout()
    path = out_dir / f"{skill}_{method}_series.png"
    _save(fig, path)
    written.append(path)
    return written
