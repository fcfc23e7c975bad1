"""Figures of IMU streams (matplotlib, Agg backend: works without a screen)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io.atomic import atomic_path  # noqa: E402
from ..sensors.imu import ImuStream  # noqa: E402


def plot_imu(stream: ImuStream, path, title: str = "", force: bool = False) -> None:
    """One row per sensor: acceleration (m/s²) and angular velocity (rad/s) over time."""
    S = stream.n_sensors
    t = stream.times
    fig, axes = plt.subplots(S, 2, figsize=(11, 1.9 * S + 0.8), sharex=True, squeeze=False)
    colors = ("tab:red", "tab:green", "tab:blue")
    for s in range(S):
        for j, (field, unit) in enumerate((("acc", "m/s²"), ("gyr", "rad/s"))):
            ax = axes[s, j]
            a = getattr(stream, field)
            if a is None:
                ax.set_axis_off()
                continue
            for k in range(3):
                ax.plot(t, a[:, s, k], color=colors[k], lw=0.8, label="xyz"[k])
            ax.set_ylabel(f"{stream.names[s]}\n{field} [{unit}]", fontsize=8)
            ax.grid(alpha=0.3)
            if s == 0:
                ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(title or f"IMU stream, {S} sensors, {stream.rate:g} Hz", fontsize=10)
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def plot_skeleton_frames(motion, path, frames=None, force: bool = False) -> None:
    """Side views (x–z plane) of the skeleton at a few frames, bones as lines."""
    q, p = motion.forward_kinematics()
    tips = motion.tip_positions()
    frames = np.linspace(0, motion.n_frames - 1, 5).astype(int) if frames is None else frames
    fig, axes = plt.subplots(1, len(frames), figsize=(2.4 * len(frames), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, f in zip(axes, frames):
        for b in range(motion.skeleton.n_bones):
            ax.plot([p[f, b, 0], tips[f, b, 0]], [p[f, b, 2], tips[f, b, 2]], "k-", lw=1.5)
        ax.set_aspect("equal")
        ax.set_title(f"t = {f / motion.rate:.2f} s", fontsize=8)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("z [m]")
    fig.tight_layout()
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
