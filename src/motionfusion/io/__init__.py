"""Readers and writers, one module per format; every unit and axis conversion happens here.

Inside the package everything is SI in a z-up world (``CONVENTIONS.md``); readers convert on the
way in, writers on the way out, and a bad file raises :class:`motionfusion.errors.FormatError`
naming the file, the line or field, and what was expected.

=====================  ===========================================================
module                 format
=====================  ===========================================================
:mod:`.formats`        one entry point per job: ``load_motion``, ``load_imu``, ``load_clip``,
                       ``save_motion``, ``describe`` (``motionfusion info``)
:mod:`.asf_amc`        Acclaim ASF skeletons and AMC motions (HDM05, CMU)
:mod:`.bvh`            Biovision BVH (channel orders, position channels, end sites)
:mod:`.c3d`            C3D marker files (via ezc3d)
:mod:`.hdf5`           the project's own container (motion, imu and the other rooms' groups)
:mod:`.broad`          BROAD orientation benchmark trials
:mod:`.imu_csv`        IMU logs as CSV (our layout and vendor layouts)
:mod:`.qmt_mat`        the qmt full-body example recording (.mat)
:mod:`.bids`           BIDS motion recordings (IMU + optical markers)
:mod:`.depth`          depth images: 16-bit PNG folders, raw uint16, .npy, the ``/depth`` group;
                       camera intrinsics from presets or JSON
:mod:`.pointcloud`     point clouds and meshes as PLY / OBJ
:mod:`.atomic`         atomic writes, output checks, interrupt handling
=====================  ===========================================================

Names are loaded on first use (``lazy_loader``).
"""
import lazy_loader as _lazy

_SUBMODULES = ["formats", "asf_amc", "bvh", "c3d", "hdf5", "broad", "imu_csv", "qmt_mat", "bids", "depth",
               "pointcloud", "atomic"]
_ATTRS = {
    "formats": ["load_motion", "load_imu", "load_clip", "save_motion", "describe"],
    "asf_amc": ["read_asf", "read_amc", "write_asf", "write_amc"],
    "bvh": ["read_bvh", "write_bvh"],
    "c3d": ["MarkerData", "read_c3d"],
    "hdf5": ["write_h5", "read_motion_h5", "read_imu_h5"],
    "broad": ["BroadTrial", "read_broad"],
    "imu_csv": ["read_imu_csv", "write_imu_csv"],
    "qmt_mat": ["read_qmt_mat"],
    "bids": ["BidsMotion", "read_bids_motion", "read_bids_imu", "read_bids_markers"],
    "depth": ["read_depth", "read_depth_h5", "write_depth_h5", "read_intrinsics", "read_views", "write_depth_pngs"],
    "pointcloud": ["read_point_cloud", "read_mesh_vertices", "write_ply"],
    "atomic": ["OutputExistsError", "Interrupted", "atomic_path", "check_new", "interrupt_guard"],
}
__getattr__, __dir__, __all__ = _lazy.attach(__name__, submodules=_SUBMODULES, submod_attrs=_ATTRS)
