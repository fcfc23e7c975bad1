"""Figures and 3-D exports. Algorithms return data; the functions here draw it.

Every function writes a file (PNG, GIF/MP4) and never overwrites one without ``force``; they
are called by the CLI and by job functions, never by the algorithm rooms. Matplotlib runs on
its non-interactive Agg backend.

* :mod:`.imu` — IMU signals and skeleton frames;
* :mod:`.orientation` — orientation error over time, body-worn sanity checks;
* :mod:`.retrieval` — distance functions, confusion, true-match distributions (ch. 3);
* :mod:`.templates` — feature matrices, templates, timelines (ch. 4);
* :mod:`.depth` — colour-coded depth frames;
* :mod:`.tracking` — depth-tracker error figures (Fig. 5.11 style), preview videos, rerun recordings;
* :mod:`.motion` — stick-figure videos of a motion (a reconstruction against its truth).

Names are loaded on first use (``lazy_loader``), so importing the package does not import matplotlib.
"""
import lazy_loader as _lazy

_SUBMODULES = ["imu", "orientation", "retrieval", "templates", "depth", "tracking", "fusion", "shape", "motion"]
_ATTRS = {
    "imu": ["plot_imu", "plot_skeleton_frames"],
    "orientation": ["plot_orientation_errors", "plot_body_sanity"],
    "retrieval": ["plot_distance_functions", "plot_true_match_distribution"],
    "templates": ["plot_feature_matrix", "plot_template", "plot_templates_overview", "plot_confusions",
                  "plot_timeline"],
    "depth": ["depth_to_rgb", "save_depth_png"],
    "tracking": ["plot_tracking_errors", "save_track_preview", "save_rerun", "write_video"],
    "fusion": ["sensor_segments", "save_fusion_preview", "save_fusion_rerun"],
    "shape": ["error_figure", "fit_figure"],
    "motion": ["save_motion_video", "check_video_path"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
