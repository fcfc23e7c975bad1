"""Contact-phase segmentation (Helten 2013, §4.3) and boundary evaluation."""
import numpy as np
import pytest

from motionfusion.features.segmentation import (contact_phases, evaluate_boundaries, filtered_norm,
                                                flights_from_motion, jumps_from_contacts, match_intervals,
                                                segment_jumps)
from motionfusion.sensors.imu import ImuStream

RATE = 100.0


def _trampoline(n_jumps=6, contact_s=0.42, flight_s=1.1, peak=70.0, noise=3.0, seed=0):
    """|a| of a synthetic routine: half-sine contact bumps of height `peak`, free fall between."""
    rng = np.random.default_rng(seed)
    parts, contacts, t = [], [], 0
    nc, nf = int(contact_s * RATE), int(flight_s * RATE)
    for i in range(n_jumps + 1):
        bump = peak * np.sin(np.pi * (np.arange(nc) + 0.5) / nc)
        parts.append(bump)
        contacts.append((t, t + nc))
        t += nc
        if i < n_jumps:
            parts.append(np.zeros(nf))
            t += nf
    a = np.abs(np.concatenate(parts) + noise * rng.standard_normal(t))
    return a, contacts


def _stream_from_norm(a):
    acc = np.zeros((len(a), 1, 3))
    acc[:, 0, 2] = a
    return ImuStream(names=["trunk"], rate=RATE, acc=acc)


def test_filter_is_a_centred_moving_average_and_spreads_nan():
    rng = np.random.default_rng(1)
    acc = rng.standard_normal((200, 3)) * 5
    a = np.linalg.norm(acc, axis=1)
    f = filtered_norm(acc, RATE, window_s=0.1)
    # interior samples: mean over the 10-sample window (uniform_filter1d centring for even widths)
    k = 57
    assert f[k] == pytest.approx(a[k - 5:k + 5].mean())
    acc[100] = np.nan
    g = filtered_norm(acc, RATE, window_s=0.1)
    # the 10-sample window of output k covers samples k−5 … k+4
    assert np.isnan(g[96:106]).all() and np.isfinite(g[:96]).all() and np.isfinite(g[106:]).all()


def test_synthetic_routine_jumps_between_contact_midpoints():
    a, contacts = _trampoline()
    s = _stream_from_norm(a)
    jumps = segment_jumps(s, tau=35.0, sensor="trunk")
    assert len(jumps) == len(contacts) - 1
    # half-sine of height 70 exceeds 35 over the middle two thirds of the contact: the detected
    # contact midpoints sit at the true midpoints (symmetry), to within the noise (2 samples)
    for j, (c0, c1) in zip(jumps, zip(contacts[:-1], contacts[1:])):
        assert abs(j.start - (c0[0] + c0[1]) // 2) <= 2 and abs(j.stop - (c1[0] + c1[1]) // 2) <= 2
        # the flight phase lies inside the true gap, extended by the sub-threshold flanks (1/6 contact)
        assert c0[1] - 9 <= j.flight_start <= c0[1] + 2 and c1[0] - 2 <= j.flight_stop <= c1[0] + 9
    truth = [(((c0[0] + c0[1]) / 2) / RATE, ((c1[0] + c1[1]) / 2) / RATE) for c0, c1 in zip(contacts[:-1], contacts[1:])]
    ev = evaluate_boundaries([j.seconds(RATE) for j in jumps], truth, tol_s=0.15)
    assert ev["recall"] == 1.0 and ev["precision"] == 1.0
    shifted = [(x + 0.2, y + 0.2) for x, y in truth]
    assert evaluate_boundaries([j.seconds(RATE) for j in jumps], shifted, tol_s=0.15)["correct"] == 0
    # a threshold above the peaks finds nothing; the thesis's 35 m/s² is below them
    assert segment_jumps(s, tau=80.0) == []


def test_a_dip_inside_a_contact_does_not_split_it():
    """A dip of a below τ in the middle contact, shorter than min_flight: that contact stays one
    phase, so the two jumps meet at its midpoint (as without the dip)."""
    c = [(0, 40), (150, 170), (173, 190), (300, 340)]
    j = jumps_from_contacts(c, min_flight=5)
    assert [(x.start, x.stop, x.flight_start, x.flight_stop) for x in j] == [(20, 170, 40, 150),
                                                                            (170, 320, 190, 300)]
    # on a signal: 8 samples of 0 in the middle of the second contact bump
    a, contacts = _trampoline(n_jumps=2, noise=0.0)
    c0, c1 = contacts[1]
    mid = (c0 + c1) // 2
    clean = segment_jumps(_stream_from_norm(a), tau=35.0, min_flight_s=0.15)
    a[mid - 4:mid + 4] = 0.0
    af = filtered_norm(np.stack([a, 0 * a, 0 * a], 1), RATE)
    assert len(contact_phases(af, tau=35.0)) == 4  # the dip splits the run …
    jumps = segment_jumps(_stream_from_norm(a), tau=35.0, min_flight_s=0.15)
    assert len(jumps) == 2 and jumps[0].stop == jumps[1].start  # … but not the contact phase
    assert abs(jumps[0].stop - mid) <= 1
    key = lambda js: [(x.start, x.stop, x.flight_start, x.flight_stop) for x in js]  # noqa: E731
    assert key(jumps) == key(clean)


def test_flight_below_rejects_standing_gaps():
    # hop, stand, hop: contact bumps with free fall between the first pair and standing (9.81) after
    bump = 30 * np.sin(np.pi * (np.arange(30) + 0.5) / 30)
    a = np.concatenate([np.full(50, 9.81), bump, np.zeros(40), bump, np.full(80, 9.81), bump, np.zeros(40), bump,
                        np.full(50, 9.81)])
    af = filtered_norm(np.stack([a, 0 * a, 0 * a], 1), RATE)
    c = contact_phases(af, tau=15.0)
    assert len(c) == 4
    assert len(jumps_from_contacts(c)) == 3  # the thesis rule: every gap is a flight
    j = jumps_from_contacts(c, af, flight_below=3.0)
    assert len(j) == 2 and j[0].stop < j[1].start  # the standing gap is not a jump


def test_interval_matching_is_one_to_one():
    truth = [(0.0, 1.0), (1.0, 2.0)]
    pred = [(0.05, 1.02), (0.1, 0.95), (1.2, 2.0)]
    pairs = match_intervals(pred, truth, tol_s=0.15)
    assert pairs == [(0, 0)]  # best match for truth 0; truth 1's start is 0.2 s off
    ev = evaluate_boundaries(pred, truth, tol_s=0.25)
    assert ev["correct"] == 2 and ev["computed"] == 3 and ev["recall"] == 1.0


def test_real_jump_cmu_13_39(shared):
    """CMU 13_39 ("jump", one jump on the floor): the trunk peaks stay below the trampoline τ."""
    from motionfusion.io.formats import load_motion
    from motionfusion.templates.data import motion_stream

    d = shared / "mocap_cmu_exercises"
    m = load_motion(d / "13_39.amc", asf=d / "13.asf", rate=120.0)  # CMU is 120 Hz (the name says 39)
    s = motion_stream(m)
    assert segment_jumps(s, tau=35.0) == []
    jumps = segment_jumps(s, tau=15.0, flight_below=3.0)
    assert len(jumps) == 1
    gt = flights_from_motion(m)
    assert len(gt) == 1
    j = jumps[0]
    ev = evaluate_boundaries([(j.flight_start / s.rate, j.flight_stop / s.rate)], gt, tol_s=0.15)
    assert ev["correct"] == 1
    # flight time from the feet: about 0.4 s (a jump of ~0.2 m)
    assert 0.3 < gt[0][1] - gt[0][0] < 0.6
