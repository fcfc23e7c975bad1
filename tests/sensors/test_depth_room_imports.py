"""The sensors room imports light: no numba kernel compiled, no matplotlib, until a name is used."""
import subprocess
import sys


def test_importing_sensors_is_light():
    code = ("import sys, motionfusion.sensors as s; import motionfusion.io.depth; "
            "from motionfusion.sensors import DepthSequence, PointCloud, CameraIntrinsics; "
            "print('numba' in sys.modules, 'matplotlib' in sys.modules, len(s.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[:2] == ["False", "False"] and int(out[2]) > 20
