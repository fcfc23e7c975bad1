"""CLI verbs — Motion templates (thesis ch. 4): templates learn, classify."""
from __future__ import annotations

from ._common import action, log, print_table, verb_group

EXAMPLES = {'templates': 'motionfusion templates learn ../shared/data/mocap_hdm05_cut/labels.csv --label-column hdm05_class --sensors thesis-ch4 --features I5A3W -o templates.h5 --plot templates/',
    'classify': 'motionfusion classify routine.h5 --templates templates.h5 --segment templates --truth truth.csv --plot timeline.png'}


def cmd_templates_learn(a) -> int:
    from ..jobs.templates import learn_templates_from_csv

    rows = learn_templates_from_csv(a.clips, a.label_column, sensors=a.sensors, features=a.features, out=a.output,
                                    plot_dir=a.plot, force=a.force, rate=a.rate,
                                    smooth_hz=None if a.smooth_hz <= 0 else a.smooth_hz, progress=True)
    log(f"wrote {a.output}" + (f" and figures in {a.plot}" if a.plot else ""))
    print_table(rows, a.format)
    return 0


def cmd_classify(a) -> int:
    from ..jobs.templates import classify_file

    tau = 35.0 if a.tau is None else a.tau
    rows, acc = classify_file(a.stream, a.templates, asf=a.asf, segment=a.segment, truth_csv=a.truth, plot=a.plot,
                              mask=a.mask, tau=tau, flight_below=a.flight_below, tolerance_s=a.tolerance, rate=a.rate,
                              force=a.force)
    print_table(rows, a.format)
    if acc is not None:
        log(f"accuracy against {a.truth}: {acc:.1%} (tolerance {a.tolerance} s)")
    if a.plot:
        log(f"wrote {a.plot}")
    return 0


def register(sub, verb) -> None:
    """Add this module's verbs to the ``motionfusion`` sub-parsers (``verb`` adds one verb)."""
    tsub = verb_group(sub, "templates", "Motion templates (thesis ch. 4).", EXAMPLES["templates"])
    sp = action(tsub, "learn", "Learn one real-valued motion template per class from labelled clips.",
                cmd_templates_learn, EXAMPLES["templates"])
    sp.add_argument("clips", help="clip CSV: file (relative to the CSV), optional asf, a label column")
    sp.add_argument("--label-column", required=True)
    sp.add_argument("--sensors", default="thesis-ch4")
    sp.add_argument("--features", default="I5A3W", help="I5A3W, A3W, I5W, I5A3 or a user set like 'F1+F9'")
    sp.add_argument("--rate", type=float, default=100.0, help="feature rate in Hz (default 100)")
    sp.add_argument("--smooth-hz", type=float, default=10.0, help="low-pass of virtual sensors (0: off)")
    sp.add_argument("-o", "--output", required=True)
    sp.add_argument("--plot", default=None, help="folder for feature-matrix and template figures")
    sp.add_argument("--force", action="store_true")
    sp.add_argument("--format", choices=("table", "csv", "json"), default="table")

    sp = verb("classify", "Segment an IMU stream (or a mocap file) and label each segment with motion templates.",
              cmd_classify)
    sp.add_argument("stream", help="IMU file (HDF5 /imu) or a mocap file whose sensors are simulated")
    sp.add_argument("--templates", required=True)
    sp.add_argument("--asf")
    sp.add_argument("--rate", "--fps", dest="rate", type=float, default=None, help="frame rate of an AMC stream in Hz")
    sp.add_argument("--segment", choices=("none", "contact", "templates"), default="none")
    sp.add_argument("--mask", choices=("none", "quantile", "weighted"), default=None)
    sp.add_argument("--tau", type=float, default=None,
                    help="contact threshold in m/s² (default 35, the thesis's trampoline value; ~15 for floor jumps)")
    sp.add_argument("--flight-below", type=float, default=None, help="require free fall below this |a| (m/s²)")
    sp.add_argument("--truth", default=None, help="CSV start_s,end_s,label to compute the accuracy")
    sp.add_argument("--tolerance", type=float, default=0.15, help="boundary tolerance in s (default 0.15)")
    sp.add_argument("--plot", default=None, help="PNG timeline (result vs ground truth)")
    sp.add_argument("--force", action="store_true")

