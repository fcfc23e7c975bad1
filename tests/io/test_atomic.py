"""Safe outputs: check_new before the work, atomic renames, interrupts that keep the old file."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from motionfusion.cli import main
from motionfusion.datasets import bundled
from motionfusion.errors import ParameterError
from motionfusion.io.atomic import Interrupted, OutputExistsError, atomic_path, check_new

AMC = str(bundled("hdm05", "amc", "HDM_bd_kickLFront1Reps_001_120.amc.gz"))
ASF = str(bundled("hdm05", "asf", "HDM_bd.asf.gz"))


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_check_new_refuses_every_bad_output(tmp_path):
    old = tmp_path / "old.h5"
    old.write_text("x")
    with pytest.raises(OutputExistsError, match="old.h5: output exists"):
        check_new([tmp_path / "new.h5", old])
    assert check_new([old, None], force=True) == [old]
    with pytest.raises(FileNotFoundError, match=r"nofolder/a.h5: output folder .*nofolder does not exist"):
        check_new([tmp_path / "nofolder" / "a.h5"])
    assert check_new([tmp_path / "nofolder" / "deeper" / "a.png"], make_parents=True)
    with pytest.raises(NotADirectoryError, match="is not a folder"):
        check_new([old / "a.h5"], make_parents=True)
    with pytest.raises(IsADirectoryError, match="is a folder"):
        check_new([tmp_path], force=True)
    with pytest.raises(ParameterError, match="the same file is named as two outputs"):
        check_new([tmp_path / "a.h5", tmp_path / "sub" / ".." / "a.h5"], make_parents=True)


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_check_new_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(PermissionError, match="ro/a.h5: output folder .* is not writable"):
            check_new([ro / "a.h5"])
    finally:
        ro.chmod(0o755)


def test_failed_or_interrupted_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_path(target, force=True) as tmp:
                open(tmp, "w").write("half")
                raise exc
        assert target.read_text() == "old" and _leftovers(tmp_path) == []
    # an interrupt that something inside swallows must still not rename the half file into place
    with pytest.raises(Interrupted) as ei:
        with atomic_path(target, force=True) as tmp:
            open(tmp, "w").write("half")
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)  # the handler runs here
            except KeyboardInterrupt:
                pass  # swallowed, as an `except BaseException` in a library or a __del__ would
            open(tmp, "a").write(" and the rest")
    assert ei.value.exit_status == 130
    assert target.read_text() == "old" and _leftovers(tmp_path) == []
    # ... also when it was swallowed during the computation, before the write began
    from motionfusion.io.atomic import interrupt_guard

    with pytest.raises(Interrupted):
        with interrupt_guard():  # the job (the CLI wraps every verb like this)
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1)
            except KeyboardInterrupt:
                pass
            with atomic_path(target, force=True) as tmp:
                open(tmp, "w").write("computed after an interrupt")
    assert target.read_text() == "old" and _leftovers(tmp_path) == []
    # an OSError about the temporary file names the user's path
    with pytest.raises(FileNotFoundError, match=r"out.txt: .*out.txt"):
        with atomic_path(target, force=True) as tmp:
            os.unlink(tmp)
            open(os.path.join(tmp, "x"))
    with atomic_path(target, force=True) as tmp:
        open(tmp, "w").write("new")
    assert target.read_text() == "new" and _leftovers(tmp_path) == []


# a CLI run whose HDF5 write stalls in the middle (the group is half written), so a signal can
# be sent while the temporary file exists
SLOW_WRITE = textwrap.dedent("""
    import sys, time
    import motionfusion.io.hdf5 as h
    real = h.write_imu_group
    def slow(f, s, *a, **k):
        f.create_group("partial")
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
        return real(f, s, *a, **k)
    h.write_imu_group = slow
    from motionfusion.cli import main
    sys.exit(main(sys.argv[1:]))
""")


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_write_exits_128_plus_signal_and_keeps_old_output(tmp_path, sig, status):
    out = tmp_path / "imu.h5"
    out.write_bytes(b"the old file")
    p = subprocess.Popen([sys.executable, "-c", SLOW_WRITE, "simulate-imu", AMC, "--asf", ASF, "-o", str(out),
                          "--force"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "writing"
        assert _leftovers(tmp_path), "the temporary file should exist during the write"
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        p.kill()
    assert p.returncode == status, err
    assert "interrupted; no output was replaced" in err and "Traceback" not in err
    assert out.read_bytes() == b"the old file"
    assert _leftovers(tmp_path) == []


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    return code, *capsys.readouterr()


def test_simulate_imu_checks_every_output_before_the_work(capsys, tmp_path):
    ok = tmp_path / "ok.h5"
    code, _, err = run(capsys, "simulate-imu", AMC, "--asf", ASF, "-o", ok, "--plot", tmp_path / "ro" / "a.png")
    assert code == 2 and "ro/a.png: output folder" in err and not ok.exists()
    code, _, err = run(capsys, "simulate-imu", AMC, "--asf", ASF, "-o", ok, "--plot", ok)
    assert code == 2 and "same file" in err and not ok.exists()
    code, _, err = run(capsys, "simulate-imu", AMC, "--asf", ASF, "-o", ok, "--smooth-hz", "-1")
    assert code == 2 and "--smooth-hz" in err and not ok.exists()
    code, _, _ = run(capsys, "simulate-imu", AMC, "--asf", ASF, "-o", ok, "--plot", tmp_path / "a.png")
    assert code == 0 and ok.exists() and (tmp_path / "a.png").exists()


def test_simulate_imu_failing_figure_leaves_no_container(capsys, tmp_path, monkeypatch):
    import motionfusion.viz.imu as vi

    def broken(*a, **k):
        raise RuntimeError("the figure failed")

    monkeypatch.setattr(vi, "plot_imu", broken)
    ok = tmp_path / "ok.h5"
    with pytest.raises(RuntimeError, match="the figure failed"):
        main(["simulate-imu", AMC, "--asf", ASF, "-o", str(ok), "--plot", str(tmp_path / "a.png")])
    assert not ok.exists() and _leftovers(tmp_path) == []
