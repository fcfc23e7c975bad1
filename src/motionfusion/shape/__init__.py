"""Personal body shape from depth images (thesis §5.2.3–5.2.4).

``io`` reads and writes SHAPE.h5 (φ, one pose per view, the full rest mesh); ``fit`` estimates
φ and the poses χ_k from K depth point clouds; ``scan`` renders the calibration views used as
test material.
"""
from .io import SHAPE_FORMAT, ShapeResult, is_shape_file, load_shape_arg, read_shape, write_shape  # noqa: F401

__all__ = ["SHAPE_FORMAT", "ShapeResult", "write_shape", "read_shape", "is_shape_file", "load_shape_arg"]
