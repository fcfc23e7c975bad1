"""Writes the small BVH fixtures of tests/io/test_bvh.py (run once; the outputs are committed).

Each file reproduces the layout of one BVH family seen in the wild, with made-up smooth motion:

* ``mixamo_style.bvh`` — Mixamo/Blender export: ``mixamorig:`` names, a non-zero ROOT OFFSET
  (the hips' rest height), 6 channels on the root only, whose positions are the hips' absolute
  position (≈ the offset), 3 ``Zrotation Xrotation Yrotation`` channels elsewhere.
* ``cmu_pymo_style.bvh`` — CMU (cgspeed) / PyMO: ``Hips``, ``LHipJoint``, ``LeftUpLeg`` …,
  ``Zrotation Yrotation Xrotation``, a non-zero ROOT OFFSET.
* ``odd_channels.bvh`` — the bvh-python test style: End Sites, every rotation order, a joint
  whose position channels follow its rotations, a joint with one position channel only, and a
  non-root joint with position channels.

    python tests/io/data/make_bvh_fixtures.py
"""
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
ROT3 = "Zrotation Xrotation Yrotation"


def _write(path, tree, n_frames, seed, root_pos):
    """tree: nested (name, offset, channels, children | end_offset)."""
    rng = np.random.default_rng(seed)
    lines, cols = ["HIERARCHY"], []

    def emit(node, depth, root=False):
        name, off, chans, rest = node
        ind = "\t" * depth
        lines.append(f"{ind}{'ROOT' if root else 'JOINT'} {name}")
        lines.append(ind + "{")
        lines.append(f"{ind}\tOFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        lines.append(f"{ind}\tCHANNELS {len(chans.split())} {chans}")
        t = np.linspace(0, 1, n_frames)
        for c in chans.split():
            if c.endswith("position"):
                k = "XYZ".index(c[0])
                base = root_pos[k] if root else off[k]
                cols.append(base + 20 * np.sin(2 * np.pi * t + k) * (1 if root else 0.1))
            else:
                a, ph = rng.uniform(10, 60), rng.uniform(0, 2 * np.pi)
                cols.append(a * np.sin(2 * np.pi * t + ph))
        if isinstance(rest, list):
            for ch in rest:
                emit(ch, depth + 1)
        else:
            lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {rest[0]:.4f} {rest[1]:.4f} {rest[2]:.4f}",
                      f"{ind}\t}}"])
        lines.append(ind + "}")

    emit(tree, 0, root=True)
    lines += ["MOTION", f"Frames: {n_frames}", "Frame Time: 0.033333"]
    data = np.stack(cols, axis=1)
    lines += [" ".join(f"{v:.4f}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")


def chain(names, offs, chans, end):
    """A serial chain of joints ending in an End Site."""
    node = end
    for n, o in reversed(list(zip(names, offs))):
        node = (n, o, chans, node)
        node = [node]
    return node[0]


def mixamo():
    m = "mixamorig:"
    spine = chain([m + "Spine", m + "Spine1", m + "Spine2"], [(0, 9.9, 0.6), (0, 11.7, 0), (0, 13.3, 0)], ROT3, None)
    neck = chain([m + "Neck", m + "Head"], [(0, 15.0, 1.0), (0, 9.6, 3.0)], ROT3, (0, 18.5, 6.5))
    arms = [chain([m + s + "Shoulder", m + s + "Arm", m + s + "ForeArm", m + s + "Hand"],
                  [(sg * 6.1, 9.1, 0.8), (sg * 12.9, 0, 0), (sg * 27.4, 0, 0), (sg * 27.7, 0, 0)], ROT3,
                  (sg * 9.0, 0, 0)) for s, sg in (("Left", 1), ("Right", -1))]
    legs = [chain([m + s + "UpLeg", m + s + "Leg", m + s + "Foot", m + s + "ToeBase"],
                  [(sg * 9.1, -6.7, -0.2), (0, -44.2, 0.3), (0, -41.8, -2.6), (0, -9.7, 10.3)], ROT3,
                  (0, 0, 8.0)) for s, sg in (("Left", 1), ("Right", -1))]

    def attach(node, kids):  # replace the innermost End Site of ``node`` by ``kids``
        name, off, ch, rest = node
        if rest is None:
            return (name, off, ch, kids)
        return (name, off, ch, [attach(rest[0], kids)])

    spine = attach(spine, [neck] + arms)
    root = (m + "Hips", (0.0, 104.3, 1.2), "Xposition Yposition Zposition " + ROT3, [spine] + legs)
    _write(HERE / "mixamo_style.bvh", root, 8, 1, root_pos=(0.0, 104.3, 1.2))


def cmu_pymo():
    r3 = "Zrotation Yrotation Xrotation"
    legs = [(s[0] + "HipJoint", (0, 0, 0), "", [chain([s + "UpLeg", s + "Leg", s + "Foot", s + "ToeBase"],
                                                          [(sg * 1.65, -1.9, 0.8), (sg * 2.6, -7.1, 0), (sg * 2.6, -7.3, 0),
                                                           (0.0, -0.6, 2.1)], r3, (0, 0, 0.9))])
            for s, sg in (("Left", 1), ("Right", -1))]
    legs = [(n, o, r3, k) for n, o, _, k in legs]
    arms = [chain([s + "Shoulder", s + "Arm", s + "ForeArm", s + "Hand"],
                  [(0, 0, 0), (sg * 3.5, 0.4, 0), (sg * 5.4, 0, 0), (sg * 3.8, 0, 0)], r3, (sg * 1.0, 0, 0))
            for s, sg in (("Left", 1), ("Right", -1))]
    head = chain(["Neck", "Neck1", "Head"], [(0, 0, 0), (0, 1.6, 0.1), (0, 1.6, 0)], r3, (0, 1.5, 0))
    spine1 = ("Spine1", (0, 2.0, 0), r3, [head] + arms)
    back = ("LowerBack", (0, 0, 0), r3, [("Spine", (0, 2.0, 0.1), r3, [spine1])])
    root = ("Hips", (9.4, 17.1, -14.0), "Xposition Yposition Zposition " + r3, legs + [back])
    _write(HERE / "cmu_pymo_style.bvh", root, 8, 2, root_pos=(9.4 + 3, 17.1, -14.0))


def odd():
    root = ("root", (1.0, 2.0, 3.0), "Xposition Yposition Zposition Yrotation Xrotation Zrotation", [
        ("lowerback", (0, 5, 0), "Xrotation Yrotation Zrotation", [
            ("neck", (0, 6, 0.5), "Zrotation Yrotation Xrotation Xposition Yposition Zposition", (0, 2, 0))]),
        ("leg_l", (2, -1, 0), "Yrotation Zrotation Xrotation", [
            ("shin_l", (0, -8, 0), "Yposition Zrotation Xrotation", (0, -7, 1))]),
        ("leg_r", (-2, -1, 0), "Xrotation Zrotation Yrotation", [
            ("shin_r", (0, -8, 0), "Zrotation Yrotation", [
                ("foot_r", (0, -7, 0), "Xposition Yposition Zposition Zrotation Xrotation Yrotation", (0, 0, 2))])]),
    ])
    _write(HERE / "odd_channels.bvh", root, 6, 3, root_pos=(0.5, 9.0, -2.0))


if __name__ == "__main__":
    mixamo()
    cmu_pymo()
    odd()
