"""The chapter-4 experiments on labelled mocap with virtual IMUs (Helten 2013, §4.6.1–4.6.2).

No trampoline recording is available, so the protocol runs on clip collections such as HDM05:

* :func:`leave_one_group_out` — templates learned on all actors but one, the held-out actor's
  clips classified (one segment per clip), for several feature sets and masking strategies;
* :func:`make_routine` — a held-out actor's clips in random order as one stream with known
  boundaries (the streams of the clips are joined, so each clip keeps its own simulated
  derivatives); :func:`routine_experiment` segments and labels it and scores it as §4.6.2 does
  (boundaries within a tolerance *and* the right label).

Clip features are computed once for the full feature set; sub-sets are column selections.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from ..features.motion_features import FEATURE_SETS, feature_names, parse_feature_set
from .classify import distances, decide
from .data import DEFAULT_LAYOUT, DEFAULT_RATE, DEFAULT_SMOOTH_HZ, clip_features, load_clip_motion
from .jobs import evaluate_segments, learn_templates
from .model import MASKS
from .search import default_unlabelled_cost, segment_optimal
from ..errors import ParameterError


@dataclass
class Clip:
    """Features (full set) of one clip, its label, group (actor) and trunk acceleration."""

    label: str
    group: str
    F: np.ndarray
    file: str = ""
    acc_trunk: np.ndarray | None = None
    extra: dict = field(default_factory=dict)


def load_clips(rows, label_column: str, group_column: str = "actor", features="I5A3W", layout=DEFAULT_LAYOUT,
               rate: float = DEFAULT_RATE, smooth_hz: float | None = DEFAULT_SMOOTH_HZ,
               progress: bool = False) -> list[Clip]:
    """Simulate sensors and compute features for every clip row (``path``/``asf_path`` set)."""
    out = []
    for r in tqdm(rows, desc="clips", unit="clip", disable=not progress):
        m = load_clip_motion(r)
        F, s = clip_features(m, features, layout, rate, smooth_hz)
        acc = s.acc[:, s.names.index("trunk")].copy() if "trunk" in s.names else None
        out.append(Clip(str(r[label_column]), str(r.get(group_column, "")), F, r.get("file", ""), acc))
    return out


def columns(full="I5A3W", subset="I5A3W") -> list[int]:
    """Column indices of feature set ``subset`` inside the matrices of ``full``."""
    names = feature_names(full)
    try:
        return [names.index(f.name) for f in parse_feature_set(subset)]
    except ValueError:
        raise ParameterError(f"feature set {subset!r} is not contained in {full!r}") from None


def confusion(y_true, y_pred, classes) -> np.ndarray:
    """Counts M[true, predicted]; predictions outside ``classes`` (e.g. '') are not counted."""
    idx = {c: i for i, c in enumerate(classes)}
    M = np.zeros((len(classes), len(classes)), dtype=int)
    for t, p in zip(y_true, y_pred):
        if p in idx:
            M[idx[t], idx[p]] += 1
    return M


def leave_one_group_out(clips, feature_sets=tuple(FEATURE_SETS), masks=MASKS, full="I5A3W", steps="thesis",
                        rounds: int = 2, progress: bool = False, keep_templates: bool = False) -> dict:
    """Leave-one-group-out classification of isolated clips.

    Returns ``{feature_set: {"by_mask": {mask: {"y_true", "y_pred", "cost", "runner_up",
    "runner_up_cost", "accuracy"}}, "templates": {group: TemplateSet} (if keep_templates)}}``.
    """
    groups = sorted({c.group for c in clips})
    out = {}
    for fs in feature_sets:
        cols = columns(full, fs)
        res = {m: {"y_true": [], "y_pred": [], "cost": [], "runner_up": [], "runner_up_cost": [], "group": []}
               for m in masks}
        kept = {}
        for g in tqdm(groups, desc=f"LOGO {fs}", disable=not progress):
            tr = [c for c in clips if c.group != g]
            te = [c for c in clips if c.group == g]
            tset = learn_templates([(c.label, c.F[:, cols], c.file) for c in tr], fs, steps=steps, rounds=rounds,
                                   self_costs=keep_templates)
            if keep_templates:
                kept[g] = tset
            for c in te:
                for m in masks:
                    d = distances(c.F[:, cols], tset, m)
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


def make_routine(clips, rng=None):
    """Clips in random order as one feature stream: ``(F, truth, order)``, truth in samples
    ``[(start, stop, label), …]`` (the acceleration of the trunk is joined the same way and
    returned in ``order``'s clips)."""
    rng = np.random.default_rng(0) if rng is None else rng
    order = rng.permutation(len(clips))
    F = np.concatenate([clips[i].F for i in order])
    b = np.cumsum([0] + [clips[i].F.shape[0] for i in order])
    truth = [(int(b[j]), int(b[j + 1]), clips[i].label) for j, i in enumerate(order)]
    return F, truth, order


def routine_experiment(clips, tsets: dict, cols, rate: float = DEFAULT_RATE, tol_s: float = 0.15, mask=None,
                       unlabelled_factor: float = 1.5, decimate: int = 2, seed: int = 0, tolerances=(0.3, 0.5)):
    """One routine per held-out group (``tsets``: group → TemplateSet learned without it).

    Returns per-group results and totals: ``accuracy`` (§4.6.2 criterion at ``tol_s``),
    ``accuracy_at`` (looser tolerances), ``overlap_label``, and per group the predicted segments
    and the routine's feature stream ``F``.
    """
    rng = np.random.default_rng(seed)
    per, tot = {}, {"moves": 0, "correct": 0, "overlap": 0, "at": {t: 0 for t in tolerances}}
    for g, tset in tsets.items():
        te = [c for c in clips if c.group == g]
        F, truth, _ = make_routine(te, rng)
        F = F[:, cols]
        lam = default_unlabelled_cost(tset, unlabelled_factor)
        segs = segment_optimal(F, tset, mask, lam, decimate=decimate)
        pred = [(a / rate, b / rate, lab) for lab, a, b in segs]
        tr = [(a / rate, b / rate, lab) for a, b, lab in truth]
        ev = evaluate_segments(pred, tr, tol_s)
        at = {t: evaluate_segments(pred, tr, t)["accuracy"] for t in tolerances}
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
