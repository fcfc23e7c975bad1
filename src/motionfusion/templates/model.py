"""Real-valued motion templates (Helten 2013, §4.5; after Müller & Röder 2006).

Learning a class template from N example feature matrices X₁ … X_N (each ``(K_n, f)``, time
first, features normalized to about [−1, 1] as in §4.4):

1. **Alignment.** Each example is aligned to a reference R by DTW (L² local cost, classic
   steps (1,1), (0,1), (1,0) so any length ratio is admissible) and *warped* onto R's time axis:
   frame k of the warped example is the mean of the example frames the path pairs with R's
   frame k (local contraction), a frame paired with several reference frames is repeated
   (local stretching) — Müller & Röder 2006, §3.
2. **Reference-free averaging** (Müller & Röder 2006): one average per choice of reference,
   T_i = mean_n warp(X_n → X_i); the N averages become the input of the next round. After
   ``rounds`` rounds they are nearly identical; the one of median length is kept as reference
   R*, so the template has a typical duration. (How many rounds and which of the final
   averages to keep is left open by the papers; 2 rounds and the median length are our choice.)
3. **Average and variance templates** (§4.5): X_C = mean_n warp(X_n → R*),
   V_C = var_n warp(X_n → R*) entry-wise (population variance, ddof = 0).

Masks (§4.5, §4.6.2):

* ``quantile`` (eq. 4.10): M_C(k, i) = 1 if V_C(k, i) ≤ Q₇₅(V_C), else 0 — the 25 % most
  variable entries are ignored;
* ``weighted``: the quantile mask with the ones of chosen features replaced by a weight
  (thesis: 5 for F9, the longitudinal angular velocity);
* ``none``: all ones (plain RMS cost).

NaN: example frames with NaN features are not allowed in learning (ParameterError naming the
example) — fill or cut the gaps first.

Shapes: N examples, K template frames, L example frames, f features; time first.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..retrieval.dtw import dtw
from ..errors import ParameterError

MASKS = ("none", "quantile", "weighted")
QUANTILE = 0.75
WEIGHT = 5.0  # thesis §4.6.2: the ones of F9 are replaced by five


def align_to(X, R, *, steps="classic") -> np.ndarray:
    """DTW warping path between a reference and an example.

    Parameters
    ----------
    X : array_like, shape (L, f)
        Example feature matrix.
    R : array_like, shape (K, f)
        Reference feature matrix.
    steps : str or array_like, optional
        DTW step sizes (:func:`motionfusion.retrieval.dtw.dtw`; default ``"classic"``).

    Returns
    -------
    path : ndarray of int, shape (P, 2)
        Pairs ``(k, ℓ)`` of reference and example frames, in order.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import align_to
    >>> align_to(np.array([[0.0], [0.0], [1.0], [2.0]]), np.array([[0.0], [1.0], [2.0]])).tolist()
    [[0, 0], [0, 1], [1, 2], [2, 3]]
    """
    _, path = dtw(R, X, step_sizes_sigma=steps, backtrack=True)
    return path


def warp_to(X, path, K: int) -> np.ndarray:
    """An example warped onto a reference of K frames along a warping path.

    Frame k of the result is the mean of the example frames paired with reference frame k.

    Parameters
    ----------
    X : array_like, shape (L, f)
        Example feature matrix.
    path : ndarray of int, shape (P, 2)
        From :func:`align_to`.
    K : int
        Number of reference frames.

    Returns
    -------
    W : ndarray, shape (K, f)

    Raises
    ------
    ParameterError
        If the path skips a reference frame.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import warp_to
    >>> X = np.array([[0.0], [0.5], [1.0], [2.0]])
    >>> warp_to(X, np.array([[0, 0], [0, 1], [1, 2], [2, 3]]), 3).tolist()
    [[0.25], [1.0], [2.0]]
    """
    X = np.asarray(X, dtype=float)
    acc = np.zeros((K, X.shape[1]))
    cnt = np.zeros(K)
    np.add.at(acc, path[:, 0], X[path[:, 1]])
    np.add.at(cnt, path[:, 0], 1.0)
    if np.any(cnt == 0):
        raise ParameterError("warping path does not cover every reference frame (use steps that advance "
                         "the reference by at most one frame)")
    return acc / cnt[:, None]


def _check(mats):
    out = []
    for n, X in enumerate(mats):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] < 2:
            raise ParameterError(f"example {n}: expected a (frames ≥ 2, f) feature matrix, got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            raise ParameterError(f"example {n}: NaN/inf features; fill or cut the gaps before learning")
        out.append(X)
    if not out:
        raise ParameterError("no examples")
    if len({X.shape[1] for X in out}) != 1:
        raise ParameterError(f"examples have different feature counts: {[X.shape[1] for X in out]}")
    return out


def average_template(mats, *, rounds: int = 2, steps="classic"):
    """Reference-free averaging (Müller & Röder 2006) of example feature matrices.

    Parameters
    ----------
    mats : sequence of array_like, shape (K_n, f)
        N ≥ 1 examples, at least 2 frames each, finite.
    rounds : int, optional
        Rounds of averaging (default 2).
    steps : str or array_like, optional
        DTW step sizes (default ``"classic"``).

    Returns
    -------
    average : ndarray, shape (K, f)
        X_C, on the time axis of the median-length final average.
    variance : ndarray, shape (K, f)
        V_C, entry-wise population variance.
    warped : ndarray, shape (N, K, f)
        The examples warped onto the template's time axis.

    Raises
    ------
    ParameterError
        For no examples, NaN/inf features, too-short examples or differing feature counts.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import average_template
    >>> A = np.sin(2 * np.pi * np.linspace(0, 1, 20))[:, None]   # one wave in 20 frames …
    >>> B = np.sin(2 * np.pi * np.linspace(0, 1, 26))[:, None]   # … and in 26
    >>> avg, var, W = average_template([A, B])
    >>> avg.shape, W.shape, bool(var.max() < 0.01)
    ((20, 1), (2, 20, 1), True)
    """
    mats = _check(mats)
    cur = mats
    for _ in range(max(0, int(rounds))):
        nxt = []
        for R in cur:
            W = [warp_to(X, align_to(X, R, steps=steps), R.shape[0]) for X in cur]
            nxt.append(np.mean(W, axis=0))
        cur = nxt
    lengths = np.array([R.shape[0] for R in cur])
    ref = cur[int(np.argsort(lengths, kind="stable")[(len(lengths) - 1) // 2])]
    W = np.stack([warp_to(X, align_to(X, ref, steps=steps), ref.shape[0]) for X in mats])
    return W.mean(axis=0), W.var(axis=0), W


def quantile_mask(variance, *, q: float = QUANTILE) -> np.ndarray:
    """Quantile mask of eq. (4.10): 1 where V_C ≤ Q_q(V_C), 0 elsewhere.

    Parameters
    ----------
    variance : array_like, shape (K, f)
        Variance template V_C.
    q : float, optional
        Quantile (default 0.75).

    Returns
    -------
    M : ndarray, shape (K, f)
        0/1 floats.

    Examples
    --------
    >>> from motionfusion.templates.model import quantile_mask
    >>> quantile_mask([[0.1, 0.2], [0.3, 0.4]]).tolist()
    [[1.0, 1.0], [1.0, 0.0]]
    """
    V = np.asarray(variance, dtype=float)
    return (V <= np.quantile(V, q)).astype(float)


def weighted_mask(mask, rows, *, weight: float = WEIGHT) -> np.ndarray:
    """The mask with its non-zero entries in the given feature columns set to ``weight`` (§4.6.2).

    Parameters
    ----------
    mask : array_like, shape (K, f)
        A mask (usually from :func:`quantile_mask`).
    rows : iterable of int
        Feature columns to weight.
    weight : float, optional
        The weight (default 5, the thesis's value for F9).

    Returns
    -------
    M : ndarray, shape (K, f)
        A new array.

    Examples
    --------
    >>> from motionfusion.templates.model import weighted_mask
    >>> weighted_mask([[1.0, 0.0], [1.0, 1.0]], [1]).tolist()
    [[1.0, 0.0], [1.0, 5.0]]
    """
    M = np.array(mask, dtype=float, copy=True)
    for r in rows:
        M[:, r] = np.where(M[:, r] > 0, weight, 0.0)
    return M


@dataclass
class MotionTemplate:
    """A class motion template: average X_C, variance V_C, and facts about its examples.

    Parameters
    ----------
    label : str
        Class label.
    average, variance : ndarray, shape (K, f)
        X_C and V_C.
    n_examples : int
        Number N of examples.
    example_lengths : list of int, optional
        Frames of each example.
    example_files : list of str, optional
        Where the examples came from.
    self_costs : ndarray, shape (N,), optional
        Δ of each example to this template (default mask).
    warped : ndarray, shape (N, K, f), optional
        The examples warped onto the template's time axis.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import learn_template
    >>> A = np.sin(2 * np.pi * np.linspace(0, 1, 20))[:, None]
    >>> t = learn_template("wave", [A, A[::-1]])
    >>> t.length, t.n_examples, t.mask(strategy="none").shape
    (20, 2, (20, 1))
    """

    label: str
    average: np.ndarray  # (K, f)
    variance: np.ndarray  # (K, f)
    n_examples: int
    example_lengths: list = field(default_factory=list)  # frames
    example_files: list = field(default_factory=list)
    self_costs: np.ndarray | None = None  # Δ of each example to this template (default mask)
    warped: np.ndarray | None = None  # (N, K, f) the examples warped onto the template's time axis

    @property
    def length(self) -> int:
        """Number of template frames K."""
        return int(self.average.shape[0])

    def mask(self, *, strategy: str = "quantile", q: float = QUANTILE, weight_rows=(), weight: float = WEIGHT):
        """The mask matrix M_C for a strategy of :data:`MASKS`.

        Parameters
        ----------
        strategy : {"quantile", "none", "weighted"}, optional
            See the module docstring.
        q : float, optional
            Quantile of the quantile mask.
        weight_rows : iterable of int, optional
            Feature columns weighted by the ``"weighted"`` strategy.
        weight : float, optional
            Their weight.

        Returns
        -------
        M : ndarray, shape (K, f)

        Raises
        ------
        ParameterError
            For an unknown strategy.

        Examples
        --------
        >>> import numpy as np
        >>> from motionfusion.templates.model import MotionTemplate
        >>> t = MotionTemplate("c", np.zeros((2, 2)), np.array([[0.1, 0.2], [0.3, 0.4]]), n_examples=3)
        >>> t.mask(strategy="quantile").tolist(), t.mask(strategy="weighted", weight_rows=[0]).tolist()
        ([[1.0, 1.0], [1.0, 0.0]], [[5.0, 1.0], [5.0, 0.0]])
        """
        if strategy == "none":
            return np.ones_like(self.average)
        if strategy == "quantile":
            return quantile_mask(self.variance, q=q)
        if strategy == "weighted":
            return weighted_mask(quantile_mask(self.variance, q=q), weight_rows, weight=weight)
        raise ParameterError(f"unknown mask strategy {strategy!r}; expected one of {', '.join(MASKS)}")


def learn_template(label: str, mats, *, rounds: int = 2, steps="classic", files=()) -> MotionTemplate:
    """A :class:`MotionTemplate` from example feature matrices (see the module docstring).

    Parameters
    ----------
    label : str
        Class label.
    mats : sequence of array_like, shape (K_n, f)
        N examples.
    rounds : int, optional
        Rounds of reference-free averaging (default 2).
    steps : str or array_like, optional
        DTW step sizes (default ``"classic"``).
    files : sequence of str, optional
        Source of each example.

    Returns
    -------
    template : MotionTemplate

    Raises
    ------
    ParameterError
        See :func:`average_template`.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import learn_template
    >>> A = np.sin(2 * np.pi * np.linspace(0, 1, 20))[:, None]
    >>> B = np.sin(2 * np.pi * np.linspace(0, 1, 26))[:, None]
    >>> t = learn_template("wave", [A, B])
    >>> t.label, t.length, t.example_lengths
    ('wave', 20, [20, 26])
    """
    avg, var, W = average_template(mats, rounds=rounds, steps=steps)
    return MotionTemplate(label=str(label), average=avg, variance=var, n_examples=len(mats),
                          example_lengths=[int(np.asarray(X).shape[0]) for X in mats],
                          example_files=[str(f) for f in files], warped=W)


@dataclass
class TemplateSet:
    """Class templates plus everything needed to compute matching features for a new stream.

    ``layout`` is the sensor layout the templates were learned with (a preset name of
    :mod:`motionfusion.sensors.layouts` or the JSON text of a custom layout), so a classifier
    can simulate matching virtual sensors on a mocap file; ``rate`` and ``smooth_hz`` are the
    stream rate and the virtual-sensor low-pass of the training data.

    Parameters
    ----------
    templates : list of MotionTemplate
        One per class, all with f features.
    features : str
        Feature set (:func:`motionfusion.features.motion_features.parse_feature_set`).
    feature_names, feature_kinds : list of str
        Per feature.
    rate : float
        Stream rate in Hz.
    layout : str
        Sensor layout (preset name or layout JSON).
    smooth_hz : float, optional
        Virtual-sensor low-pass of the training data.
    mask : str, optional
        Default mask strategy (``"quantile"``).
    quantile, weight : float, optional
        Mask parameters.
    weight_features : list of str, optional
        Features weighted by the ``"weighted"`` mask (default: the omega features).
    steps : str, optional
        DTW steps of the matching (default ``"thesis"``).
    rounds : int, optional
        Rounds of averaging used in learning.
    label_column : str, optional
        The clip-list column the labels came from.
    meta : dict, optional
        Provenance.

    Examples
    --------
    >>> import numpy as np
    >>> from motionfusion.templates.model import TemplateSet, learn_template
    >>> A = np.sin(2 * np.pi * np.linspace(0, 1, 20))[:, None]
    >>> ts = TemplateSet([learn_template("wave", [A, A])], "omega(trunk)", ["omega(trunk)"], ["omega"],
    ...                  rate=100.0, layout="thesis-ch4")
    >>> ts.labels, ts.weight_features, ts.weight_rows()
    (['wave'], ['omega(trunk)'], [0])
    >>> ts.costs()[0].K
    20
    """

    templates: list
    features: str
    feature_names: list
    feature_kinds: list
    rate: float
    layout: str
    smooth_hz: float | None = None
    mask: str = "quantile"
    quantile: float = QUANTILE
    weight: float = WEIGHT
    weight_features: list = field(default_factory=list)  # names; default: the omega features
    steps: str = "thesis"
    rounds: int = 2
    label_column: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.weight_features:
            self.weight_features = [n for n, k in zip(self.feature_names, self.feature_kinds) if k == "omega"]
        self._cache = {}

    @property
    def labels(self) -> list[str]:
        """Class labels, in template order."""
        return [t.label for t in self.templates]

    def weight_rows(self) -> list[int]:
        """Feature columns of :attr:`weight_features`.

        Returns
        -------
        rows : list of int
        """
        return [self.feature_names.index(n) for n in self.weight_features if n in self.feature_names]

    def masks(self, *, strategy: str | None = None) -> list[np.ndarray]:
        """One mask matrix per template for a strategy (default: the set's own).

        Parameters
        ----------
        strategy : str, optional
            One of :data:`MASKS`.

        Returns
        -------
        masks : list of ndarray, shape (K_c, f)
        """
        strategy = strategy or self.mask
        return [t.mask(strategy=strategy, q=self.quantile, weight_rows=self.weight_rows(), weight=self.weight)
                for t in self.templates]

    def costs(self, *, strategy: str | None = None, decimate: int = 1):
        """Cached :class:`~motionfusion.templates.costs.MaskedCost` objects, one per template.

        Parameters
        ----------
        strategy : str, optional
            Mask strategy (default: the set's own).
        decimate : int, optional
            With ``decimate`` > 1: of every ``decimate``-th template frame.

        Returns
        -------
        costs : list of MaskedCost
        """
        from .costs import MaskedCost

        key = (strategy or self.mask, int(decimate))
        if key not in self._cache:
            d = key[1]
            self._cache[key] = [MaskedCost(t.average[::d], M[::d])
                                for t, M in zip(self.templates, self.masks(strategy=key[0]))]
        return self._cache[key]
