"""Motion templates in the project's HDF5 container: the ``/templates`` group.

Layout (``templates_version`` 1, inside ``format_version`` 1 of :mod:`motionfusion.io.hdf5`)::

    /templates             attrs: templates_version, features (feature-set string), feature_names,
                                  feature_kinds (JSON lists), layout (preset name or layout JSON),
                                  rate [Hz], smooth_hz (−1 = none), mask, quantile, weight,
                                  weight_features (JSON), steps, rounds, label_column, meta (JSON)
        <i>/               one group per class template (i = 0, 1, …), attrs label, n_examples
            average     (K, f)  float64  X_C                   units "1"
            variance    (K, f)  float64  V_C                   units "1"
            warped      (N, K, f) float32 examples on the template's time axis (optional)
            example_lengths (N,) int64  frames at ``rate``
            example_files   (N,) str
            self_costs  (N,)    float64  Δ_C of each training example (optional)

Masks are not stored: they follow from V_C and the strategy (eq. 4.10) when loaded.

Shapes: K template frames, f features, N training examples.
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import FormatError
from ..io import hdf5
from .model import MotionTemplate, TemplateSet

TEMPLATES_VERSION = 1


def write_templates_group(f, tset: TemplateSet, *, name: str = "templates") -> None:
    """Write a template set as a group (layout in the module docstring).

    Parameters
    ----------
    f : h5py.Group
        Parent group (usually the file from :func:`motionfusion.io.hdf5.create`).
    tset : TemplateSet
        The templates.
    name : str, optional
        Group name (default ``"templates"``).

    Examples
    --------
    See :func:`save_templates`, which calls it.
    """
    g = f.create_group(name)
    g.attrs["templates_version"] = TEMPLATES_VERSION
    g.attrs["features"] = tset.features
    g.attrs["feature_names"] = json.dumps(list(tset.feature_names))
    g.attrs["feature_kinds"] = json.dumps(list(tset.feature_kinds))
    g.attrs["layout"] = tset.layout
    g.attrs["rate"] = float(tset.rate)
    g.attrs["smooth_hz"] = -1.0 if tset.smooth_hz is None else float(tset.smooth_hz)
    g.attrs["mask"] = tset.mask
    g.attrs["quantile"] = float(tset.quantile)
    g.attrs["weight"] = float(tset.weight)
    g.attrs["weight_features"] = json.dumps(list(tset.weight_features))
    g.attrs["steps"] = tset.steps
    g.attrs["rounds"] = int(tset.rounds)
    g.attrs["label_column"] = tset.label_column
    g.attrs["meta"] = hdf5.dumps_json(tset.meta)
    for i, t in enumerate(tset.templates):
        h = g.create_group(str(i))
        h.attrs["label"] = t.label
        h.attrs["n_examples"] = int(t.n_examples)
        for k in ("average", "variance"):
            h.create_dataset(k, data=np.asarray(getattr(t, k), dtype=np.float64)).attrs["units"] = "1"
        if t.warped is not None:
            h.create_dataset("warped", data=np.asarray(t.warped, dtype=np.float32),
                             compression="gzip", compression_opts=4).attrs["units"] = "1"
        h.create_dataset("example_lengths", data=np.asarray(t.example_lengths, dtype=np.int64)).attrs["units"] = "frames"
        h.create_dataset("example_files", data=np.array([str(x) for x in t.example_files], dtype=object),
                         dtype=hdf5.STRING_DTYPE)
        if t.self_costs is not None:
            h.create_dataset("self_costs", data=np.asarray(t.self_costs, dtype=np.float64)).attrs["units"] = "1"


def save_templates(path, tset: TemplateSet, *, force: bool = False, sources=()) -> None:
    """Write a template set to a new container (atomic; no overwrite without ``force``).

    Parameters
    ----------
    path : str or os.PathLike
        The container to write.
    tset : TemplateSet
        The templates.
    force : bool, optional
        Replace an existing file.
    sources : iterable of str, optional
        Source files, stored as a root attribute.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is False.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from motionfusion.templates.io import load_templates, save_templates
    >>> from motionfusion.templates.model import TemplateSet, learn_template
    >>> A = np.sin(2 * np.pi * np.linspace(0, 1, 20))[:, None]
    >>> ts = TemplateSet([learn_template("wave", [A, A])], "omega(trunk)", ["omega(trunk)"], ["omega"],
    ...                  rate=100.0, layout="thesis-ch4")
    >>> tmp = tempfile.TemporaryDirectory(); p = os.path.join(tmp.name, "t.h5")
    >>> save_templates(p, ts)
    >>> back = load_templates(p)
    >>> back.labels, back.rate, bool(np.allclose(back.templates[0].average, ts.templates[0].average))
    (['wave'], 100.0, True)
    >>> tmp.cleanup()
    """
    with hdf5.create(path, force=force, sources=sources) as f:
        write_templates_group(f, tset)


def read_templates_group(g, *, path="") -> TemplateSet:
    """Read a group written by :func:`write_templates_group`.

    Parameters
    ----------
    g : h5py.Group
        The templates group.
    path : str, optional
        The file, for messages.

    Returns
    -------
    tset : TemplateSet

    Raises
    ------
    FormatError
        For another ``templates_version`` or a damaged group.
    """
    v = int(g.attrs.get("templates_version", 0))
    if v < 1 or v > TEMPLATES_VERSION:
        raise FormatError(path, f"/templates has templates_version {v}; this motionfusion reads {TEMPLATES_VERSION}")
    try:
        templates = []
        for k in sorted(g, key=int):
            h = g[k]
            templates.append(MotionTemplate(
                label=str(h.attrs["label"]), average=h["average"][()], variance=h["variance"][()],
                n_examples=int(h.attrs["n_examples"]), example_lengths=h["example_lengths"][()].tolist(),
                example_files=hdf5.read_strings(h["example_files"]),
                self_costs=h["self_costs"][()] if "self_costs" in h else None,
                warped=h["warped"][()].astype(np.float64) if "warped" in h else None))
        sm = float(g.attrs["smooth_hz"])
        return TemplateSet(
            templates=templates, features=str(g.attrs["features"]),
            feature_names=json.loads(g.attrs["feature_names"]), feature_kinds=json.loads(g.attrs["feature_kinds"]),
            rate=float(g.attrs["rate"]), layout=str(g.attrs["layout"]), smooth_hz=None if sm < 0 else sm,
            mask=str(g.attrs["mask"]), quantile=float(g.attrs["quantile"]), weight=float(g.attrs["weight"]),
            weight_features=json.loads(g.attrs["weight_features"]), steps=str(g.attrs["steps"]),
            rounds=int(g.attrs["rounds"]), label_column=str(g.attrs.get("label_column", "")),
            meta=json.loads(g.attrs.get("meta", "{}")))
    except (KeyError, ValueError) as e:
        raise FormatError(path, f"/templates is incomplete or damaged ({e})") from None


def load_templates(path) -> TemplateSet:
    """Read the ``/templates`` group of a container.

    Parameters
    ----------
    path : str or os.PathLike
        The container.

    Returns
    -------
    tset : TemplateSet

    Raises
    ------
    FormatError
        If the file is not a readable container, has no ``/templates`` or a damaged one.

    Examples
    --------
    See :func:`save_templates`.
    """
    with hdf5.open_checked(path, "templates") as f:
        return read_templates_group(f["templates"], path=path)
