"""Classification with motion templates (Helten 2013, §4.6, eq. 4.11–4.12).

For an unknown segment with feature matrix Y (L × f) and a class template X_C (K × f) with mask
M_C, the distance is

.. math:: \\Delta_C(Y) = \\frac{1}{K}\\,\\mathrm{DTW}(X_C, Y),

the full (start-to-end) DTW cost under the masked local cost c of eq. (4.11)
(:mod:`motionfusion.templates.costs`) divided by the template length; the label is the class
with the smallest Δ_C. Every result also carries the runner-up class and its distance, so a
user sees how clear the decision was (a margin ``runner_up_cost − cost`` near 0 is a toss-up).

DTW steps: ``"thesis"`` — (3,1), (1,3), (2,1), (1,2), (1,1) as in the retrieval distance of
§3.2.1 (each step advances both sequences, so a path exists only for length ratios up to about
3 and Δ_C = ∞ beyond: such a segment is not an instance of that class) — or ``"classic"``
(1,1), (0,1), (1,0). A segment for which every Δ_C is ∞ gets the label ``""``.

A whole stream (``classify --segment none``) is usually longer than the templates: a stream of
eight squats is more than three times as long as the squat template, so its full DTW to every
template is ∞. :func:`classify_whole` then labels the stream by the *best occurrence* of each
template in it (the minimum of the masked subsequence DTW Δ_C(ℓ) of
:mod:`motionfusion.templates.search`, the same Δ_C on the best-matching stretch) and says so in
the result's ``note``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..retrieval.dtw import STEPS_CLASSIC, STEPS_THESIS, dtw
from .model import TemplateSet
from ..errors import ParameterError


#: Step sets: name → (steps (Δk template, Δℓ segment), multiplicative weights)
STEP_SETS = {
    # thesis steps with the local cost weighted by the template frames a step advances, so the
    # weights along any path add up to K and Δ_C = DTW / K is a weighted mean local cost
    "thesis": (STEPS_THESIS, np.array([3.0, 1.0, 2.0, 1.0, 1.0])),
    # thesis steps with unit weights (a path over a long template visits fewer than K cells,
    # so Δ_C = DTW / K favours long templates)
    "thesis-unweighted": (STEPS_THESIS, np.ones(5)),
    "classic": (STEPS_CLASSIC, np.ones(3)),
}


def step_config(steps):
    """(step array, weights_mul) for a name of :data:`STEP_SETS`."""
    try:
        return STEP_SETS[steps]
    except KeyError:
        raise ParameterError(f"unknown DTW steps {steps!r}; expected one of {', '.join(STEP_SETS)}") from None


@dataclass
class SegmentResult:
    """A labelled segment ``[start, stop)`` (samples) of a stream."""

    start: int
    stop: int
    label: str
    cost: float
    runner_up: str
    runner_up_cost: float
    costs: dict = field(default_factory=dict)
    note: str = ""  # how the label was found when not by the segment's full DTW

    @property
    def margin(self) -> float:
        return self.runner_up_cost - self.cost

    def row(self, rate: float) -> dict:
        """The CLI's row: start_s, end_s, label, cost, runner_up, runner_up_cost."""
        row = {"start_s": round(self.start / rate, 3), "end_s": round(self.stop / rate, 3), "label": self.label,
               "cost": float(self.cost), "runner_up": self.runner_up, "runner_up_cost": float(self.runner_up_cost)}
        if self.note:
            row["note"] = self.note
        return row


def template_distance(cost, Y, *, steps="thesis") -> float:
    """Δ_C(Y) (eq. 4.12) for a :class:`~motionfusion.templates.costs.MaskedCost` template."""
    Y = np.asarray(Y, dtype=float)
    if Y.shape[0] == 0:
        return float("inf")
    C = cost.matrix(Y)
    st, wm = step_config(steps)
    return dtw(C=C, step_sizes_sigma=st, weights_mul=wm) / cost.K


def distances(Y, tset: TemplateSet, *, mask: str | None = None, steps: str | None = None,
              decimate: int = 1) -> np.ndarray:
    """Δ_C(Y) for every template of the set, in set order (``decimate`` > 1: on every
    ``decimate``-th frame of ``Y`` and of the templates, a ``decimate``²-fold saving)."""
    steps = steps or tset.steps
    Y = np.asarray(Y, dtype=float)[::max(1, int(decimate))]
    return np.array([template_distance(c, Y, steps=steps)
                     for c in tset.costs(strategy=mask, decimate=max(1, int(decimate)))])


def decide(d: np.ndarray, labels) -> tuple[str, float, str, float]:
    """(label, cost, runner-up label, runner-up cost) from distances; '' where none is finite.

    The runner-up is the best template of a *different* class (a set may hold several templates
    per class)."""
    order = np.argsort(d, kind="stable")
    if not np.isfinite(d[order[0]]):
        return "", float("inf"), "", float("inf")
    best = labels[order[0]]
    for j in order[1:]:
        if labels[j] != best:
            return best, float(d[order[0]]), labels[j], float(d[j])
    return best, float(d[order[0]]), "", float("inf")


def classify(Y, tset: TemplateSet, *, mask: str | None = None, steps: str | None = None,
             start: int = 0) -> SegmentResult:
    """Label one segment's feature matrix ``Y`` (L × f) by the nearest template."""
    d = distances(Y, tset, mask=mask, steps=steps)
    lab, c, r, rc = decide(d, tset.labels)
    return SegmentResult(start, start + int(np.asarray(Y).shape[0]), lab, c, r, rc,
                         {t: float(v) for t, v in zip(tset.labels, d)})


def classify_whole(Y, tset: TemplateSet, *, mask: str | None = None, steps: str | None = None,
                   rate: float | None = None) -> SegmentResult:
    """Label a whole stream ``Y`` (L × f): by full DTW if it fits every template, else by the best
    occurrence of each template in it (see the module docstring; ``note`` says which and why).

    Parameters
    ----------
    Y : np.ndarray [shape=(L, f)]
        The stream's features.
    tset : TemplateSet
    mask, steps : str, optional
        As in :func:`classify`.
    rate : float, optional
        Hz, to state durations in the note.

    Returns
    -------
    SegmentResult
        Over the whole stream; ``note`` is empty when full DTW decided.

    Examples
    --------
    A template of 20 frames and a stream of five of its repetitions (100 frames, more than three
    times as long, so full DTW is ∞ for it):

    >>> from motionfusion.templates.model import learn_template
    >>> t = np.sin(np.linspace(0, 2 * np.pi, 20))[:, None] * [1.0, 0.5]
    >>> tset = TemplateSet([learn_template("wave", [t, t]), learn_template("flat", [0 * t, 0 * t])],
    ...                    "custom", ["x", "y"], ["v", "v"], 100.0, "custom", None)
    >>> r = classify_whole(np.tile(t, (5, 1)), tset)
    >>> r.label, r.note.startswith("best occurrence")
    ('wave', True)
    """
    Y = np.asarray(Y, dtype=float)
    r = classify(Y, tset, mask=mask, steps=steps)
    L = Y.shape[0]
    costs = list(tset.costs(strategy=mask))
    too_long = [t.label for t, c in zip(tset.templates, costs) if not np.isfinite(r.costs[t.label]) and L > c.K]
    if not too_long:
        return r
    from .search import masked_subsequence_dtw

    d = np.array([np.min(masked_subsequence_dtw(Y, c, steps=steps or tset.steps)[0], initial=np.inf) for c in costs])
    lab, c, ru, rc = decide(d, tset.labels)
    dur = (lambda n: f"{n / rate:.2f} s") if rate else (lambda n: f"{n} frames")
    if lab:
        which = "every template" if len(too_long) == len(costs) else ", ".join(too_long)
        note = (f"best occurrence: the stream ({dur(L)}) is too long for one instance of {which}; "
                "--segment templates labels every move")
    else:
        note = f"no template fits the stream ({dur(L)}) even in part (too short, or missing features)"
    return SegmentResult(0, L, lab, c, ru, rc, {t: float(v) for t, v in zip(tset.labels, d)}, note)


def classify_segments(F, segments, tset: TemplateSet, *, mask: str | None = None,
                      steps: str | None = None) -> list[SegmentResult]:
    """Label the segments ``[(start, stop), …]`` (samples) of a feature stream ``F`` (N × f)."""
    F = np.asarray(F, dtype=float)
    return [classify(F[s:e], tset, mask=mask, steps=steps, start=s) for s, e in segments]


def example_distances(Y, tset: TemplateSet, *, mask: str | None = None, steps: str | None = None) -> np.ndarray:
    """Per class, the smallest Δ of ``Y`` to the class's training examples *warped onto the
    template's time axis*, each compared under the class mask (a nearest-neighbour variant of
    eq. 4.12 over the learned, masked templates; needs templates with ``warped`` examples)."""
    from .costs import MaskedCost

    steps = steps or tset.steps
    out = np.full(len(tset.templates), np.inf)
    for i, (t, M) in enumerate(zip(tset.templates, tset.masks(strategy=mask))):
        if t.warped is None:
            raise ParameterError(f"template {t.label!r} has no warped examples (learned without them)")
        out[i] = min(template_distance(MaskedCost(W, M), Y, steps=steps) for W in t.warped)
    return out


def classify_nearest_example(Y, tset: TemplateSet, *, mask: str | None = None, start: int = 0) -> SegmentResult:
    """Label by the nearest warped training example under its class mask (see :func:`example_distances`)."""
    d = example_distances(Y, tset, mask=mask)
    lab, c, r, rc = decide(d, tset.labels)
    return SegmentResult(start, start + int(np.asarray(Y).shape[0]), lab, c, r, rc,
                         {t: float(v) for t, v in zip(tset.labels, d)})
