"""Motion-template figures after Helten 2013, ch. 4: feature matrices (Fig. 4.7), average /
variance / masked templates (Fig. 4.8, 4.9), confusion matrices (Fig. 4.10) and a routine
timeline, ground truth against the result (Fig. 4.11). PNG through matplotlib's Agg backend;
every file is written atomically (``motionfusion.io.atomic``)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..io.atomic import atomic_path, check_new  # noqa: E402


def _save(fig, path, dpi=110, force=True):
    with atomic_path(path, force=force) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)


def _matrix(ax, A, names, rate, title, cmap="RdBu_r", vmin=-1.0, vmax=1.0, masked=None):
    A = np.asarray(A, dtype=float).T  # features as rows, as in the thesis
    if masked is not None:
        A = np.ma.masked_where(np.asarray(masked).T == 0, A)
    cm = plt.get_cmap(cmap).with_extremes(bad="0.75")
    K = A.shape[1]
    im = ax.imshow(A, aspect="auto", cmap=cm, vmin=vmin, vmax=vmax, interpolation="nearest",
                   extent=(0, K / rate, len(names) - 0.5, -0.5))
    ax.set_yticks(range(len(names)), names, fontsize=7)
    ax.set_title(title, fontsize=8)
    return im


def plot_feature_matrix(F, names, rate: float, path, title: str = "", force: bool = True) -> None:
    """A feature matrix F(D), features as rows over time (thesis Fig. 4.7)."""
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(names) + 1.4))
    im = _matrix(ax, F, names, rate, title or "feature matrix")
    ax.set_xlabel("time [s]")
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    _save(fig, path, force=force)


def plot_template(t, tset, path, strategy: str | None = None, force: bool = True) -> None:
    """Template computation (thesis Fig. 4.8): up to three warped examples, average X_C,
    variance V_C, and the masked template (masked-out entries grey)."""
    names, rate = tset.feature_names, tset.rate
    ex = [] if t.warped is None else list(t.warped[:3])
    n = len(ex) + 3
    fig, axes = plt.subplots(n, 1, figsize=(6.5, n * (0.22 * len(names) + 0.7)), sharex=True)
    for i, W in enumerate(ex):
        _matrix(axes[i], W, names, rate, f"({'abc'[i]}) example {i + 1} warped onto the template")
    _matrix(axes[len(ex)], t.average, names, rate, f"(d) average template X_C ({t.label}, N = {t.n_examples})")
    vmax = float(np.max(t.variance)) or 1.0
    _matrix(axes[len(ex) + 1], t.variance, names, rate, "(e) variance template V_C", cmap="Greys", vmin=0, vmax=vmax)
    M = t.mask(strategy=strategy or tset.mask, q=tset.quantile, weight_rows=tset.weight_rows(), weight=tset.weight)
    _matrix(axes[len(ex) + 2], t.average, names, rate,
            f"(f) masked template ({strategy or tset.mask} mask; grey = masked out)", masked=M)
    axes[-1].set_xlabel("template time [s]")
    fig.tight_layout()
    _save(fig, path, force=force)


def plot_templates_overview(tset, path, strategy: str | None = None, force: bool = True) -> None:
    """All masked class templates (thesis Fig. 4.9)."""
    T = tset.templates
    cols = 2 if len(T) > 3 else 1
    rows = int(np.ceil(len(T) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, rows * (0.2 * len(tset.feature_names) + 0.8)),
                             squeeze=False)
    for ax, t, M in zip(axes.flat, T, tset.masks(strategy=strategy)):
        _matrix(ax, t.average, tset.feature_names, tset.rate, f"{t.label} ({t.length / tset.rate:.2f} s)", masked=M)
    for ax in list(axes.flat)[len(T):]:
        ax.axis("off")
    fig.tight_layout()
    _save(fig, path, force=force)


def plot_confusion(M, classes, path, title: str = "", force: bool = True, ax=None) -> None:
    """Confusion matrix, fractions per true class (thesis Fig. 4.10: true class on the abscissa,
    assigned class on the ordinate, dark = many)."""
    M = np.asarray(M, dtype=float)
    P = M / np.maximum(M.sum(axis=1, keepdims=True), 1)
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(0.42 * len(classes) + 2.8, 0.42 * len(classes) + 2.4))
    ax.imshow(P.T, cmap="Greys", vmin=0, vmax=1)
    short = [c[:12] for c in classes]
    ax.set_xticks(range(len(classes)), short, rotation=60, ha="right", fontsize=6)
    ax.set_yticks(range(len(classes)), short, fontsize=6)
    for i in range(len(classes)):
        for j in range(len(classes)):
            if M[i, j]:
                ax.text(i, j, f"{P[i, j]:.0%}", ha="center", va="center", fontsize=5,
                        color="w" if P[i, j] > 0.5 else "k")
    ax.set_xlabel("true class", fontsize=7)
    ax.set_ylabel("assigned class", fontsize=7)
    acc = np.trace(M) / max(M.sum(), 1)
    ax.set_title(f"{title} ({acc:.1%})", fontsize=8)
    if own:
        fig.tight_layout()
        _save(fig, path, force=force)


def plot_confusions(mats: dict, classes, path, force: bool = True) -> None:
    """Several confusion matrices side by side (one per feature set, as Fig. 4.10 (a)–(d))."""
    n = len(mats)
    fig, axes = plt.subplots(1, n, figsize=(n * (0.4 * len(classes) + 2.2), 0.4 * len(classes) + 2.4), squeeze=False)
    for ax, (name, M) in zip(axes[0], mats.items()):
        plot_confusion(M, classes, None, title=name, ax=ax)
    fig.tight_layout()
    _save(fig, path, force=force)


def plot_timeline(rows, truth, duration: float, path, classes=None, title: str = "", force: bool = True) -> None:
    """A routine: ground truth (red boxes) against the classification (black bars), one row per
    class (thesis Fig. 4.11). ``rows``: dicts with start_s, end_s, label; ``truth``:
    ``(start_s, end_s, label)`` or None."""
    check_new([path], force=force)
    labels = list(classes or [])
    for r in rows:
        if r["label"] and r["label"] not in labels:
            labels.append(r["label"])
    for t in truth or []:
        if t[2] not in labels:
            labels.append(t[2])
    y = {lab: i for i, lab in enumerate(labels)}
    fig, ax = plt.subplots(figsize=(12, 0.3 * len(labels) + 1.5))
    for r in rows:
        if r["label"] in y:
            ax.add_patch(plt.Rectangle((r["start_s"], y[r["label"]] - 0.35), r["end_s"] - r["start_s"], 0.7,
                                       color="k", lw=0))
    for s, e, lab in truth or []:
        ax.add_patch(plt.Rectangle((s, y[lab] - 0.45), e - s, 0.9, fill=False, ec="tab:red", lw=1.2))
    ax.set_xlim(0, duration)
    ax.set_ylim(len(labels) - 0.5, -0.5)
    ax.set_yticks(range(len(labels)), [lab[:22] for lab in labels], fontsize=7)
    ax.set_xlabel("time [s]")
    ax.set_title(title + "  (red: ground truth, black: result)", fontsize=9)
    fig.tight_layout()
    _save(fig, path, force=True)
