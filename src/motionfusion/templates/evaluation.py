"""The chapter-4 experiments on labelled mocap with virtual IMUs (Helten 2013, §4.6.1–4.6.2).

No trampoline recording is available, so the protocol runs on clip collections such as HDM05:

* :func:`leave_one_group_out` — templates learned on all actors but one, the held-out actor's
  clips classified (one segment per clip), for several feature sets and masking strategies;
* :func:`make_routine` — a held-out actor's clips in random order as one stream with known
  boundaries (the streams of the clips are joined, so each clip keeps its own simulated
  derivatives); :func:`routine_experiment` segments and labels it and scores it as §4.6.2 does
  (boundaries within a tolerance *and* the right label).

Clip features are computed once for the full feature set; sub-sets are column selections.

Shapes: N frames of a clip or routine, f features, c classes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..features.motion_features import FEATURE_SETS, feature_names, parse_feature_set
from .classify import distances, decide
from .data import DEFAULT_LAYOUT, DEFAULT_RATE, DEFAULT_SMOOTH_HZ, clip_features, load_clip_motion
from .jobs import evaluate_segments, learn_templates
from .model import MASKS
from .search import default_unlabelled_cost, segment_optimal
from ..errors import ParameterError
from ..progress import Progress, track


@dataclass
class Clip:
    """Features (full set) of one clip, its label, group (actor) and trunk acceleration.

    Parameters
    ----------
    label : str
        Class label.
    group : str
        Group (actor) for leave-one-group-out.
    F : ndarray, shape (N, f)
        Features of the full set.
    file : str, optional
        Source file.
    acc_trunk : ndarray, shape (N, 3), optional
        Acceleration of the trunk sensor.
    extra : dict, optional
        Anything else (e.g. ground-truth flights).
    """

    label: str
    group: str
    F: np.ndarray
    file: str = ""
    acc_trunk: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def load_clips(rows, label_column: str, *, group_column: str = "actor", features="I5A3W", layout=DEFAULT_LAYOUT,
               rate: float = DEFAULT_RATE, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
               progress: Progress = False) -> list[Clip]:
    """Simulate sensors and compute features for every clip row (``path``/``asf_path`` set).

    Parameters
    ----------
    rows : iterable of dict
        Clip-list rows (e.g. :func:`motionfusion.datasets.bundled_clips`).
    label_column : str
        Column holding the class label.
    group_column : str, optional
        Column holding the group (default ``"actor"``).
    features : str or sequence, optional
        The full feature set (default ``"I5A3W"``).
    layout, rate, smooth_hz
        As in :func:`motionfusion.templates.data.motion_stream`.
    progress : bool or callable, optional
        Progress convention of :mod:`motionfusion.progress`.

    Returns
    -------
    clips : list of Clip

    Examples
    --------
    >>> from motionfusion.datasets import bundled_clips
    >>> from motionfusion.templates.evaluation import load_clips
    >>> rows = [r for r in bundled_clips() if "hop" in r["file"]][:2]
    >>> clips = load_clips(rows, "hdm05_class", features="A3W")
    >>> [c.F.shape[1] for c in clips], clips[0].acc_trunk.shape[1]
    ([4, 4], 3)
    """
    out = []
    for r in track(rows, progress=progress, desc="clips", unit="clip"):
        m = load_clip_motion(r)
        F, s = clip_features(m, features=features, layout=layout, rate=rate, smooth_hz=smooth_hz)
        acc = s.acc[:, s.names.index("trunk")].copy() if "trunk" in s.names else None
        out.append(Clip(str(r[label_column]), str(r.get(group_column, "")), F, r.get("file", ""), acc))
    return out


def columns(full="I5A3W", subset="I5A3W") -> list[int]:
    """Column indices of feature set ``subset`` inside the matrices of ``full``.

    Parameters
    ----------
    full, subset : str or sequence
        Feature sets (:func:`motionfusion.features.motion_features.parse_feature_set`).

    Returns
    -------
    cols : list of int

    Raises
    ------
    ParameterError
        If ``subset`` has a feature ``full`` lacks.

    Examples
    --------
    >>> from motionfusion.templates.evaluation import columns
    >>> columns("I5A3W", "A3W")
    [5, 6, 7, 8]
    """
    names = feature_names(full)
    try:
        return [names.index(f.name) for f in parse_feature_set(subset)]
    except ValueError:
        raise ParameterError(f"feature set {subset!r} is not contained in {full!r}") from None


def confusion(y_true, y_pred, classes) -> np.ndarray:
    """Confusion counts M[true, predicted]; predictions outside ``classes`` (e.g. '') are not counted.

    Parameters
    ----------
    y_true, y_pred : sequence of str
        True and predicted labels.
    classes : sequence of str
        The c classes, in row/column order.

    Returns
    -------
    M : ndarray of int, shape (c, c)

    Examples
    --------
    >>> from motionfusion.templates.evaluation import confusion
    >>> confusion(["a", "a", "b"], ["a", "b", ""], ["a", "b"]).tolist()
    [[1, 1], [0, 0]]
    """
    idx = {c: i for i, c in enumerate(classes)}
    M = np.zeros((len(classes), len(classes)), dtype=int)
    for t, p in zip(y_true, y_pred):
        if p in idx:
            M[idx[t], idx[p]] += 1
    return M


def leave_one_group_out(clips, *, feature_sets=tuple(FEATURE_SETS), masks=MASKS, full="I5A3W", steps="thesis",
                        rounds: int = 2, progress: Progress = False, keep_templates: bool = False) -> dict:
    """Leave-one-group-out classification of isolated clips.

    Templates are learned on every group but one and the held-out group's clips are classified,
    one segment per clip, for each feature set and mask strategy.

    Parameters
    ----------
    clips : list of Clip
        Features of the ``full`` set.
    feature_sets : iterable of str, optional
        Feature sets to evaluate (default the four of the thesis).
    masks : iterable of str, optional
        Mask strategies (default all of :data:`~motionfusion.templates.model.MASKS`).
    full : str, optional
        The feature set of ``clips``' matrices.
    steps : str, optional
        DTW steps of the matching.
    rounds : int, optional
        Rounds of template averaging.
    progress : bool or callable, optional
        Progress convention of :mod:`motionfusion.progress`.
    keep_templates : bool, optional
        Also return the template set of each fold (with self costs).

    Returns
    -------
    results : dict
        ``{feature_set: {"by_mask": {mask: {"y_true", "y_pred", "cost", "runner_up",
        "runner_up_cost", "group", "accuracy"}}, "templates": {group: TemplateSet}}}``
        (``templates`` empty unless ``keep_templates``).

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.evaluation import Clip, leave_one_group_out
    >>> rng = np.random.default_rng(0)
    >>> wave = np.sin(np.linspace(0, 2 * np.pi, 30))[:, None]
    >>> def clip(label, g, x):
    ...     return Clip(label, g, x + 0.05 * rng.standard_normal((30, 1)))
    >>> clips = [clip(lab, g, x) for g in "ABC" for lab, x in (("wave", wave), ("flat", 0 * wave))]
    >>> r = leave_one_group_out(clips, feature_sets=["phi(trunk)"], masks=["none"], full="phi(trunk)")
    >>> r["phi(trunk)"]["by_mask"]["none"]["accuracy"]
    1.0
    """
    groups = sorted({c.group for c in clips})
    out = {}
    for fs in feature_sets:
        cols = columns(full, fs)
        res = {m: {"y_true": [], "y_pred": [], "cost": [], "runner_up": [], "runner_up_cost": [], "group": []}
               for m in masks}
        kept = {}
        for g in track(groups, progress=progress, desc=f"LOGO {fs}"):
            tr = [c for c in clips if c.group != g]
            te = [c for c in clips if c.group == g]
            tset = learn_templates([(c.label, c.F[:, cols], c.file) for c in tr], features=fs, steps=steps,
                                   rounds=rounds, self_costs=keep_templates)
            if keep_templates:
                kept[g] = tset
            for c in te:
                for m in masks:
                    d = distances(c.F[:, cols], tset, mask=m)
                    lab, cost, r, rc = decide(d, tset.labels)
                    R = res[m]
                    R["y_true"].append(c.label)
                    R["y_pred"].append(lab)
                    R["cost"].append(cost)
                    R["runner_up"].append(r)
                    R["runner_up_cost"].append(rc)
                    R["group"].append(g)
        for m in masks:
            R = res[m]
            R["accuracy"] = float(np.mean(np.array(R["y_true"]) == np.array(R["y_pred"])))
        out[fs] = {"by_mask": res, "templates": kept}
    return out


def make_routine(clips, *, rng=None):
    """Clips in random order as one feature stream with known boundaries.

    Parameters
    ----------
    clips : list of Clip
        The clips.
    rng : numpy.random.Generator, optional
        Random source (default ``default_rng(0)``).

    Returns
    -------
    F : ndarray, shape (N, f)
        The clips' features joined.
    truth : list of (int, int, str)
        ``(start, stop, label)`` in samples, stop exclusive.
    order : ndarray of int
        The clip order.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.evaluation import Clip, make_routine
    >>> clips = [Clip("a", "g", np.zeros((3, 1))), Clip("b", "g", np.ones((2, 1)))]
    >>> F, truth, order = make_routine(clips, rng=np.random.default_rng(1))
    >>> F.shape, sorted(b - a for a, b, _ in truth)
    ((5, 1), [2, 3])
    """
    rng = np.random.default_rng(0) if rng is None else rng
    order = rng.permutation(len(clips))
    F = np.concatenate([clips[i].F for i in order])
    b = np.cumsum([0] + [clips[i].F.shape[0] for i in order])
    truth = [(int(b[j]), int(b[j + 1]), clips[i].label) for j, i in enumerate(order)]
    return F, truth, order


def routine_experiment(clips, tsets: dict, cols, *, rate: float = DEFAULT_RATE, tol_s: float = 0.15, mask=None,
                       unlabelled_factor: float = 1.5, decimate: int = 2, seed: int = 0, tolerances=(0.3, 0.5)):
    """One routine per held-out group, segmented and labelled, scored as in §4.6.2.

    Parameters
    ----------
    clips : list of Clip
        Features of the full set.
    tsets : dict
        Group → TemplateSet learned without that group.
    cols : list of int
        Columns of the templates' features in the clips' matrices (:func:`columns`).
    rate : float, optional
        Stream rate in Hz.
    tol_s : float, optional
        Boundary tolerance in seconds of the §4.6.2 criterion.
    mask : str, optional
        Mask strategy (default: each set's own).
    unlabelled_factor : float, optional
        Scale of the cost of an unlabelled frame
        (:func:`motionfusion.templates.search.default_unlabelled_cost`).
    decimate : int, optional
        Template decimation in the segmentation search.
    seed : int, optional
        Seed of the routine order.
    tolerances : tuple of float, optional
        Looser tolerances also reported.

    Returns
    -------
    result : dict
        ``per_group`` (per group: ``eval``, ``accuracy_at``, ``pred``, ``truth``, ``duration_s``,
        ``F``), ``accuracy``, ``overlap_label``, ``accuracy_at`` and ``moves`` over all groups.

    Examples
    --------
    Two synthetic moves, a routine of four clips; the templates need self costs (they set the
    cost of an unlabelled frame):

    >>> import numpy as np
    >>> from motionfusion.templates.evaluation import Clip, routine_experiment
    >>> from motionfusion.templates.model import TemplateSet, learn_template
    >>> rng = np.random.default_rng(0)
    >>> x = np.linspace(0, 2 * np.pi, 40)[:, None]
    >>> moves = {"wave": np.sin(x), "bump": 1 - np.cos(x)}
    >>> def noisy(a):
    ...     return a + 0.05 * rng.standard_normal(a.shape)
    >>> clips = [Clip(lab, "A", noisy(a)) for lab, a in moves.items() for _ in range(2)]
    >>> temps = [learn_template(lab, [noisy(a), noisy(a)]) for lab, a in moves.items()]
    >>> for t in temps:
    ...     t.self_costs = np.array([0.1])
    >>> tset = TemplateSet(temps, "phi(trunk)", ["phi(trunk)"], ["phi"], rate=100.0, layout="thesis-ch4",
    ...                    mask="none")
    >>> r = routine_experiment(clips, {"A": tset}, [0])
    >>> r["moves"], r["accuracy"]
    (4, 1.0)
    """
    rng = np.random.default_rng(seed)
    per, tot = {}, {"moves": 0, "correct": 0, "overlap": 0, "at": {t: 0 for t in tolerances}}
    for g, tset in tsets.items():
        te = [c for c in clips if c.group == g]
        F, truth, _ = make_routine(te, rng=rng)
        F = F[:, cols]
        lam = default_unlabelled_cost(tset, factor=unlabelled_factor)
        segs = segment_optimal(F, tset, mask=mask, unlabelled_cost=lam, decimate=decimate)
        pred = [(a / rate, b / rate, lab) for lab, a, b in segs]
        tr = [(a / rate, b / rate, lab) for a, b, lab in truth]
        ev = evaluate_segments(pred, tr, tol_s=tol_s)
        at = {t: evaluate_segments(pred, tr, tol_s=t)["accuracy"] for t in tolerances}
        per[g] = {"eval": ev, "accuracy_at": at, "pred": pred, "truth": tr, "duration_s": F.shape[0] / rate,
                  "F": F}
        tot["moves"] += ev["moves"]
        tot["correct"] += ev["correct"]
        tot["overlap"] += round(ev["overlap_label"] * ev["moves"])
        for t in tolerances:
            tot["at"][t] += round(at[t] * ev["moves"])
    n = max(tot["moves"], 1)
    return {"per_group": per, "accuracy": tot["correct"] / n, "overlap_label": tot["overlap"] / n,
            "accuracy_at": {t: v / n for t, v in tot["at"].items()}, "moves": tot["moves"]}
