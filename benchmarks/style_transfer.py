"""Style-transfer quality: every synthesis form side by side, and what the controls do to the default.

For every pair (Bandai normal vs the seven other Bandai styles, CMU 142_08 vs 142_02 and 142_09,
the built-in demo pairs) and alpha in 0, 0.25, ..., 1 it prints, per variant:

* fid0: mean joint distance from A at alpha = 0 (mm; target <= 1)
* mono: features (where A and B clearly differ) whose gap share rises with alpha / all such features
* min1: the smallest gap share at alpha = 1 (target >= 0.8), max1 the largest
* skate: the largest foot skating over alpha, as a ratio to A's (target <= 1.1); the summary also
  counts it against the larger of A's and B's own (B's feet may slide more than A's)
* sk+: the largest excess of the weighted skating measure (:func:`motionviewer.core.metrics.skating_mm`)
  over ``1.2 max(A's, B's own) + 0.5`` mm/frame, over alpha (target <= 0: issue 26)
* pen: the deepest foot below A's floor over alpha (mm; target <= 5)
* jit: the largest jitter over alpha as a ratio to A's (target <= 1.5), to warped B's, and (jitAB)
  to the larger of A's and B's own (a B that shakes more than A, as CMU 142_02 and 142_09 do at
  2.1-2.6x 142_08's, cannot be reached within 1.5x A's)
* kept: how much of B's own gait B in A's timing keeps (:func:`motionviewer.core.quality.b_kept`;
  a warp that holds B still makes every gap share meaningless; target >= 0.8)
* rest: the largest joint move of bone restoration (mm; target <= 20)
* peaks: the largest offset (frames) of a swing peak of either foot from A's (target <= 2)
* ms: median time of an alpha change (blend + post-processing, decomposition cached; target < 2 ms
  at 600 frames)

Variants: ``paper`` (the paper's reconstruction-only synthesis at the paper's k = 10, f = 0.1, one
level, left-ankle DTW, no foot locking: what the tool did first), ``naive`` (per-frame
interpolation of A and warped B's joint positions), ``interp`` (the baseline: A's bones turned
toward warped B's, stride-blended root, feet planted), ``interp-floor`` (the same with the feet only
kept above the floor: the default before issue 26), ``default`` (the ``difference`` synthesis: A
plus alpha times the sparse basic motions of B's difference from A, feet planted), ``diff-floor``
(the same, feet only kept above the floor).

After the table, the controls of the default at alpha = 1 (issue 26's done-when): the mean joint
distance the result moves with k = 1, f = 0.05, levels = 1, and between exchanging level 1 and
level 2 (targets >= 5, 5, 5 and 10 mm); the difference's energy the levels capture, the first
level's share, and the components' cancellation (sum of their energies over the energy of their
sum; the output warns above 3).

Run: ``python benchmarks/style_transfer.py [--quick] [--more] [--json out.json]``. Needs ../shared/data
for the real pairs (the demo pairs always run).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motionviewer.core.pipeline import Params, Session  # noqa: E402
from motionviewer.core.quality import measure, monotone  # noqa: E402
from motionviewer.sources import open_motion  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
BANDAI = ["angry", "happy", "not-confident", "old", "proud", "sad", "tired"]
DEMO = [("demo:neutral", "demo:limp-left"), ("demo:neutral", "demo:old"), ("demo:happy", "demo:sad"),
        ("demo:neutral", "demo:angry")]

VARIANTS = {
    "paper": (dict(synthesis="paper", feet="off", k=10, f=0.1, levels=1, dtw_feature="height", dtw_open=False), False),
    "naive": (dict(synthesis="interpolate", feet="off"), True),
    "interp": (dict(synthesis="interpolate"), False),
    "interp-floor": (dict(synthesis="interpolate", feet="floor"), False),
    "default": (dict(), False),
    "diff-floor": (dict(feet="floor"), False),
}


#: more pairs for ``--more``: the CMU pairs swapped, Bandai styles against each other (not normal),
#: the demo pairs the other way round (the warp, the feet and the jitter meet other cadences)
MORE = [("cmu-142/142_09.bvh", "cmu-142/142_08.bvh"), ("cmu-142/142_02.bvh", "cmu-142/142_08.bvh"),
        ("bandai-walks/dataset-1_walk_angry_001.bvh", "bandai-walks/dataset-1_walk_normal_001.bvh"),
        ("bandai-walks/dataset-1_walk_old_001.bvh", "bandai-walks/dataset-1_walk_proud_001.bvh"),
        ("bandai-walks/dataset-1_walk_sad_001.bvh", "bandai-walks/dataset-1_walk_happy_001.bvh"),
        ("bandai-walks/dataset-1_walk_tired_001.bvh", "bandai-walks/dataset-1_walk_not-confident_001.bvh")]
MORE_DEMO = [("demo:limp-left", "demo:neutral"), ("demo:old", "demo:angry")]


def more_pairs():
    """The ``--more`` pairs that are here (the shared ones need ../shared/data)."""
    return [(str(DATA / a), str(DATA / b)) for a, b in MORE if (DATA / a).is_file() and (DATA / b).is_file()] + MORE_DEMO


def pairs(quick=False):
    out = []
    bandai = DATA / "bandai-walks"
    if bandai.is_dir():
        styles = BANDAI[:2] if quick else BANDAI
        out += [(str(bandai / "dataset-1_walk_normal_001.bvh"), str(bandai / f"dataset-1_walk_{s}_001.bvh"))
                for s in styles]
    cmu = DATA / "cmu-142"
    if cmu.is_dir() and not quick:
        out += [(str(cmu / "142_08.bvh"), str(cmu / f"{b}.bvh")) for b in ("142_02", "142_09")]
    return out + (DEMO[:1] if quick else DEMO)


def summarise(m):
    rows = m["rows"]
    ref = m["reference"]
    shares = {k: [r["gap_share"][k] for r in rows] for k in rows[0]["gap_share"] if rows[-1]["gap_share"][k] is not None}
    at1 = [v[-1] for v in shares.values()]
    rest = [r["restore_max_mm"] for r in rows if r["restore_max_mm"] is not None]
    return {
        "fid0": rows[0]["distance_to_a_mm"],
        "mono": sum(monotone(v) for v in shares.values()), "n_feat": len(shares),
        "min1": min(at1) if at1 else float("nan"), "max1": max(at1) if at1 else float("nan"),
        "skate": max(r["foot_skate_mm"] for r in rows) / max(ref["foot_skate_a_mm"], 1e-9),
        "skate_ab": max(r["foot_skate_mm"] for r in rows) / max(ref["foot_skate_a_mm"], ref["foot_skate_b_mm"], 1e-9),
        "sk_excess": max(r["skating_mm"] for r in rows) - 1.2 * max(ref["skating_a_mm"], ref["skating_b_mm"]) - 0.5,
        "pen": max(r["floor_penetration_mm"] for r in rows),
        "jit": max(r["jitter_mm"] for r in rows) / max(ref["jitter_a_mm"], 1e-9),
        "jit_b": max(r["jitter_mm"] for r in rows) / max(ref["jitter_b_warped_mm"], ref["jitter_a_mm"], 1e-9),
        "jit_own": max(r["jitter_mm"] for r in rows) / max(ref["jitter_b_mm"], ref["jitter_a_mm"], 1e-9),
        "kept": ref["b_kept"],
        "rest": max(rest) if rest else float("nan"),
        "peaks": max(max(r["peak_offset_l"], r["peak_offset_r"]) for r in rows),
        "ms": float(np.median([r["blend_ms"] for r in rows])),
        "shares1": {k: v[-1] for k, v in shares.items()},
        "failing": sorted(k for k, v in shares.items() if not monotone(v) or v[-1] < 0.8),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two Bandai pairs and one demo pair")
    ap.add_argument("--json", help="write every figure to this file")
    ap.add_argument("--more", action="store_true", help="also 8 more pairs: the CMU pairs swapped, Bandai styles "
                    "against each other, the demo pairs the other way")
    args = ap.parse_args(argv)
    table, everything = [], {}
    selected = pairs(args.quick) + (more_pairs() if args.more else [])
    for a, b in selected:
        s = Session(open_motion(a), open_motion(b))
        label = f"{Path(a).stem[-12:]} vs {Path(b).stem[-14:]}"
        everything[label] = {}
        for name, (kw, naive) in VARIANTS.items():
            m = measure(s, Params(**kw), naive=naive)
            summ = summarise(m)
            everything[label][name] = {"summary": summ, "measure": m}
            table.append((label, name, summ))
    hdr = f"{'pair':30s} {'variant':12s} {'fid0':>6s} {'mono':>6s} {'min1':>6s} {'max1':>6s} {'skate':>6s} " \
          f"{'sk+':>6s} {'pen':>6s} {'jit':>5s} {'jit_b':>5s} {'jitAB':>5s} {'kept':>5s} {'rest':>6s} {'peaks':>5s} {'ms':>6s}  failing features"
    print(hdr)
    for label, name, s in table:
        print(f"{label:30s} {name:12s} {s['fid0']:6.1f} {s['mono']:>3d}/{s['n_feat']:<2d} {s['min1']:6.2f} {s['max1']:6.2f} "
              f"{s['skate']:6.2f} {s['sk_excess']:6.2f} {s['pen']:6.1f} {s['jit']:5.2f} {s['jit_b']:5.2f} {s['jit_own']:5.2f} {s['kept']:5.2f} {s['rest']:6.1f} "
              f"{s['peaks']:5.0f} {s['ms']:6.2f}  {','.join(s['failing'])}")
    print("\nper variant over all pairs (counts of pairs meeting each target):")
    for name in VARIANTS:
        rows = [s for _, n, s in table if n == name]
        ok = lambda f: sum(1 for s in rows if f(s))  # noqa: E731
        print(f"  {name:12s} fid0<=1: {ok(lambda s: s['fid0'] <= 1)}/{len(rows)}  all features monotone & >=0.8: "
              f"{ok(lambda s: not s['failing'])}/{len(rows)}  skate<=1.1xA: {ok(lambda s: s['skate'] <= 1.1)}  "
              f"weighted skating within 1.2x max(A, B) + 0.5: {ok(lambda s: s['sk_excess'] <= 0)}  "
              f"skate<=1.1x max(A, B): {ok(lambda s: s['skate_ab'] <= 1.1)}  pen<=5: {ok(lambda s: s['pen'] <= 5)}  jitter<=1.5xA: {ok(lambda s: s['jit'] <= 1.5)}  "
              f"jitter<=1.5x max(A, B own): {ok(lambda s: s['jit_own'] <= 1.5)}  B kept>=0.8: {ok(lambda s: s['kept'] >= 0.8)}  "
              f"rest<=20: {ok(lambda s: s['rest'] <= 20)}  peaks<=2: {ok(lambda s: s['peaks'] <= 2)}  "
              f"median ms: {np.median([s['ms'] for s in rows]):.2f}")
    everything["controls"] = controls_table(selected)
    exchange_table(selected)
    if args.json:
        Path(args.json).write_text(json.dumps(everything, indent=1, default=float))


def controls_table(pair_list):
    """What k, f, the levels and the exchanged level do to the default's alpha = 1 result (mm)."""
    from motionviewer.core.metrics import pose_distance_mm

    print("\ncontrols of the default at alpha = 1: mm moved by k = 1, f = 0.05, levels = 1, and exchanging "
          "level 2 instead of 1 (targets >= 5, 5, 5, 10); the difference captured, level 1's share, cancellation")
    out = {}
    for a, b in pair_list:
        s = Session(open_motion(a), open_motion(b))
        p = Params(alpha=1.0)
        default = s.synthesize(p)
        base = default.motion.positions
        row = {name: pose_distance_mm(s.synthesize(p.replace(**ch)).motion.positions, base)
               for name, ch in (("k1", dict(k=1)), ("f005", dict(f=0.05)), ("levels1", dict(levels=1)))}
        e1, e2 = (s.synthesize(p.replace(mode="exchange", level=i)).motion.positions for i in (1, 2))
        row["exchange2"] = pose_distance_mm(e1, e2)
        sc = default.metrics["style_components"]
        row.update(captured=sc["captured"], level1=sc["levels"][0]["energy_share"], cancellation=sc["cancellation"])
        label = f"{Path(a).stem[-12:]} vs {Path(b).stem[-14:]}"
        out[label] = row
        print(f"  {label:30s} k=1 {row['k1']:5.1f}  f=0.05 {row['f005']:5.1f}  levels=1 {row['levels1']:5.1f}  "
              f"L2 vs L1 {row['exchange2']:5.1f}  captured {row['captured']:.3f}  L1 {row['level1']:.2f}  "
              f"cancel {row['cancellation']:.2f}")
    return out


def exchange_table(pair_list, levels=7):
    """What each basic motion carries: exchange level i alone (alpha = 1, default post-processing).

    Prints, per pair and level, the median share of the A->B gap over the features where A and B
    clearly differ, the number of those features moved at least a quarter of the way, and the
    level's share of the difference's energy.
    """
    print(f"\nexchange of one basic motion of {levels} (alpha = 1): median gap share / features moved >= 0.25 "
          f"/ energy share of the level")
    for a, b in pair_list:
        s = Session(open_motion(a), open_motion(b))
        cells = []
        for level in range(levels):
            r = s.synthesize(Params(mode="exchange", levels=levels, level=level + 1, alpha=1.0))  # levels count from 1
            shares = [v for v in r.metrics["style"]["gap_share"].values() if v is not None]
            energy = r.metrics["style_components"]["levels"][level]["energy_share"]
            med = float(np.median(shares)) if shares else float("nan")
            moved = sum(v >= 0.25 for v in shares)
            cells.append(f"L{level + 1}: {med:5.2f} {moved}/{len(shares)} {energy:4.2f}")
        print(f"  {Path(a).stem[-12:]} vs {Path(b).stem[-14:]:16s} " + "   ".join(cells))


if __name__ == "__main__":
    main()
