"""The resume manifest of a batch and content digests of its files.

``OUT_DIR/batch_manifest.json`` holds one entry per finished file::

    {"format": "motionfusion-batch", "version": 1,
     "tasks": {KEY: {"fingerprint": …, "inputs": {PATH: SHA256}, "argv": […],
                     "outputs": {PATH: SHA256}, "seconds": …}}}

The fingerprint hashes the verb's options and every input's content, so a rerun skips a file
only when nothing changed and its outputs are still the ones recorded; a file whose input or
options changed is redone with ``--force`` (without it the batch stops before any work, naming
the earlier run's options: its outputs are not replaced unasked). The manifest is rewritten atomically after every finished file: a batch stopped at
any point keeps what it finished.

Examples
--------
>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> (d / "a.txt").write_text("x")
1
>>> file_digest(d / "a.txt")[:12]
'2d711642b726'
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ..errors import FormatError

__all__ = ["Manifest", "file_digest", "content_digest", "MANIFEST_NAME"]

MANIFEST_NAME = "batch_manifest.json"


def file_digest(path, *, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's bytes (hex).

    Parameters
    ----------
    path : path-like
    chunk : int
        Read size in bytes.

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for b in iter(lambda: f.read(chunk), b""):
            h.update(b)
    return h.hexdigest()


def content_digest(path) -> str:
    """Digest of what a file holds, or of a folder's files (sorted relative paths and digests).

    An HDF5 file is digested by its content — every group's and dataset's name, attributes,
    dtype, shape and values, in sorted order — not by its bytes: the HDF5 library places
    variable-length strings in a global heap whose addresses can differ between two writes of
    the same data. Any other file is digested by its bytes (:func:`file_digest`).
    """
    p = Path(path)
    if p.is_dir():
        h = hashlib.sha256()
        for q in sorted(x for x in p.rglob("*") if x.is_file() and x.name != MANIFEST_NAME):
            h.update(str(q.relative_to(p)).encode() + b"\0" + content_digest(q).encode())
        return h.hexdigest()
    with open(p, "rb") as f:
        is_h5 = f.read(8) == b"\x89HDF\r\n\x1a\n"
    return _h5_digest(p) if is_h5 else file_digest(p)


def _h5_digest(path) -> str:
    import h5py
    import numpy as np

    h = hashlib.sha256()

    def value_bytes(v) -> bytes:
        a = np.asarray(v)
        if a.dtype.kind == "O" or a.dtype.kind in "SU":
            return json.dumps([x.decode() if isinstance(x, bytes) else str(x) for x in a.reshape(-1).tolist()]
                              ).encode() + str(a.shape).encode()
        return str(a.dtype).encode() + str(a.shape).encode() + np.ascontiguousarray(a).tobytes()

    def attrs(obj):
        for k in sorted(obj.attrs):
            h.update(b"@" + k.encode() + b"=" + value_bytes(obj.attrs[k]))

    with h5py.File(path, "r") as f:
        attrs(f)
        names = []
        f.visit(names.append)
        for n in sorted(names):
            obj = f[n]
            h.update(b"/" + n.encode())
            attrs(obj)
            if isinstance(obj, h5py.Dataset):
                h.update(value_bytes(obj.asstr()[()] if h5py.check_string_dtype(obj.dtype) else obj[()]))
    return h.hexdigest()


class Manifest:
    """The manifest of one output folder (see the module docstring)."""

    def __init__(self, path):
        self.path = Path(path)
        self.tasks: dict[str, dict] = {}
        if self.path.is_file():
            try:
                d = json.loads(self.path.read_text())
            except json.JSONDecodeError as e:
                raise FormatError(self.path, f"not a batch manifest (bad JSON: {e.msg}); move it away to start over",
                                  line=e.lineno) from None
            if not isinstance(d, dict) or d.get("format") != "motionfusion-batch":
                raise FormatError(self.path, "not a motionfusion batch manifest")
            self.tasks = dict(d.get("tasks", {}))

    @staticmethod
    def fingerprint(argv, inputs: dict[str, str]) -> str:
        """Hash of the options and the inputs' digests."""
        return hashlib.sha256(json.dumps([list(map(str, argv)), sorted(inputs.items())]).encode()).hexdigest()

    def is_complete(self, key: str, fingerprint: str, outputs) -> bool:
        """True when ``key`` finished with this fingerprint and its outputs are unchanged."""
        e = self.tasks.get(key)
        if not e or e.get("fingerprint") != fingerprint:
            return False
        rec = e.get("outputs", {})
        return all(Path(o).exists() and rec.get(str(o)) == content_digest(o) for o in outputs)

    def owns_outputs(self, key: str, outputs) -> bool:
        """True when every existing output of ``key`` is the very file an earlier run recorded
        (so replacing it loses nothing the user wrote), and at least one exists."""
        rec = self.tasks.get(key, {}).get("outputs", {})
        existing = [o for o in outputs if Path(o).exists()]
        return bool(existing) and all(rec.get(str(o)) == content_digest(o) for o in existing)

    def record(self, key: str, fingerprint: str, inputs: dict, argv, outputs, seconds: float) -> None:
        """Record a finished task and rewrite the manifest atomically."""
        self.tasks[key] = {"fingerprint": fingerprint, "inputs": inputs, "argv": list(map(str, argv)),
                           "outputs": {str(o): content_digest(o) for o in outputs}, "seconds": round(seconds, 3)}
        self.save()

    def save(self) -> None:
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"format": "motionfusion-batch", "version": 1, "tasks": self.tasks}, indent=1))
        os.replace(tmp, self.path)
