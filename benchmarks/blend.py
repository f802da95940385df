"""Speed of an alpha change, 600 frames: the default synthesis and the paper's, target under 2 ms.

The default (issue 26): A's style representation plus alpha times the carried basic motions of the
A-to-B difference (precomputed), every bone renormalised and rebuilt one tree level at a time, the
root walked with the rebuilt steps, the feet planted (one pentadiagonal solve a foot, core/_plant.c)
and solved by IK.
The paper's form (issue 2): blend + denormalise + bone-length restoration. Baseline for both,
measured in the same run: the straightforward paper implementation, which redoes the core
components, the component matching and the basis products for every alpha (no precomputed
Blender) and restores bone lengths by walking the tree one joint at a time.
Run: python benchmarks/blend.py
"""

from __future__ import annotations

import numpy as np

from _common import median_ms, row, shared
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params, Session
from motionviewer.core.preprocess import resample
from motionviewer.core.skeleton import map_to_canonical
from motionviewer.core.synthesis import Blender, restore_bone_lengths


def clip(path, n=600):
    m = resample(map_to_canonical(load_motion(path)), 30)
    return m.with_positions(m.positions[:n])


def restore_joint_by_joint(positions, parents, lengths):
    """The plain tree walk (one joint at a time), as the baseline implementation."""
    out = np.empty_like(positions)
    out[:, 0] = positions[:, 0]
    for j in range(1, positions.shape[1]):
        p = parents[j]
        d = positions[:, j] - positions[:, p]
        out[:, j] = out[:, p] + d * (lengths[j] / np.linalg.norm(d, axis=-1, keepdims=True))
    return out


def main():
    a, b = clip(shared("cmu-142/142_08.bvh")), clip(shared("cmu-142/142_09.bvh"))
    s = Session(a, b)
    p = Params(k=10, f=0.1, levels=1, synthesis="paper", feet="off")
    r = s.synthesize(p)
    prep = r.prepared
    bl = s.blender(p)
    bm1, bm2 = r.basic_motions
    alphas = iter(np.tile(np.linspace(0, 1, 37), 100))
    print(f"alpha change, {prep.n_frames} frames x {len(prep.joint_names)} joints (CMU 142_08 + 142_09); the paper's rows at K = 10")

    def ours():
        al = next(alphas)
        return restore_bone_lengths(prep.to_world(bl(al), al), prep.parents, prep.lengths)

    def naive():
        al = next(alphas)
        fresh = Blender.build(bm1, bm2, p.mode, p.reading, p.level_index)
        return restore_joint_by_joint(prep.to_world(fresh(al), al), prep.parents, prep.lengths)

    ours_ms, _ = median_ms(ours, repeat=200, warmup=10)
    blend_ms, _ = median_ms(lambda: bl(0.5), repeat=200)
    den_ms, X = median_ms(lambda: prep.to_world(bl(0.5), 0.5), repeat=200)
    res_ms, _ = median_ms(lambda: restore_bone_lengths(X, prep.parents, prep.lengths), repeat=200)
    naive_ms, _ = median_ms(naive, repeat=100, warmup=5)
    full_ms, _ = median_ms(lambda: s.synthesize(p.replace(alpha=next(alphas))), repeat=100, warmup=5)
    default = Params()
    s.synthesize(default)
    stages = ("blend", "denormalise", "restore", "feet")
    per = {k: [] for k in stages}
    for _ in range(200):
        t = s.synthesize(default.replace(alpha=float(next(alphas)))).timings_ms
        for k in stages:
            per[k].append(t.get(k, 0.0))
    tot = sorted(sum(v) for v in zip(*per.values()))
    default_ms = tot[len(tot) // 2]
    row(f"default: A + alpha x the style's basic motions (k = {default.k}, {default.levels} levels), rebuilt, "
        "feet planted", default_ms, "ms",
        f"target < 2 ms; ratio to the paper baseline below (another form, k = 10) {default_ms / naive_ms:.3f}")
    for k in ("blend", "feet"):
        row(f"  of which {k}", sorted(per[k])[len(per[k]) // 2], "ms")
    row("paper: blend + denormalise + restore (precomputed)", ours_ms, "ms", "target < 2 ms")
    row("  of which blend", blend_ms, "ms")
    row("  blend + denormalise", den_ms, "ms")
    row("  restoration", res_ms, "ms")
    row("baseline: rebuild blend, walk tree joint by joint", naive_ms, "ms", f"ratio {ours_ms / naive_ms:.3f}")
    row("Session.synthesize (all metrics, cached stages)", full_ms, "ms")


if __name__ == "__main__":
    main()
