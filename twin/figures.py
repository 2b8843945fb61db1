"""PNG figures of runs (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def motor_responses(series: dict, kind: str, path: Path) -> Path:
    """Reference and achieved angle of each joint for the ``step`` or ``ramp`` test (paper Figure 7)."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for joint, colour in (("rear", "tab:blue"), ("front", "tab:orange")):
        s = series[f"{kind}_{joint}"]
        axes[0].plot(s["t"], s["angle"], color=colour, label=f"{joint} joint")
        axes[0].plot(s["t"], s["reference"], color=colour, linestyle="--", linewidth=0.8)
        axes[1].plot(s["t"], s["voltage"], color=colour, label=f"{joint} motor")
    axes[0].set_ylabel("angle (rad); dashed: reference")
    axes[1].set_ylabel("voltage (V)")
    axes[1].set_xlabel("time (s)")
    axes[0].set_title(f"{kind} response on the twin")
    for ax in axes:
        ax.legend(loc="best")
        ax.grid(alpha=0.3)
    return _save(fig, path)
