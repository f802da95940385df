"""Style-transfer quality: the paper's reading, the new default and a naive baseline, side by side.

For every pair (Bandai normal vs the seven other Bandai styles, CMU 142_08 vs 142_02 and 142_09,
the built-in demo pairs) and alpha in 0, 0.25, ..., 1 it prints, per variant:

* fid0: mean joint distance from A at alpha = 0 (mm; target <= 1)
* mono: features (where A and B clearly differ) whose gap share rises with alpha / all such features
* min1: the smallest gap share at alpha = 1 (target >= 0.8), max1 the largest
* skate: the largest foot skating over alpha, as a ratio to A's (target <= 1.1); the summary also
  counts it against the larger of A's and B's own (B's feet may slide more than A's)
* pen: the deepest foot below A's floor over alpha (mm; target <= 5)
* jit: the largest jitter over alpha as a ratio to A's (target <= 1.5), and to warped B's
* rest: the largest joint move of bone restoration (mm; target <= 20)
* peaks: the largest offset (frames) of a swing peak of either foot from A's (target <= 2)
* ms: median time of an alpha change (blend + post-processing, decomposition cached; target < 2 ms
  at 600 frames)

Variants: ``paper`` (the paper's reconstruction-only synthesis, left-ankle DTW, no foot locking:
what the tool did before), ``naive`` (per-frame interpolation of A and warped B's joint positions,
both-feet DTW), ``delta`` (A plus the components' change and the residual's, in bone directions,
stride-matched root, feet locked), ``interp`` (A turned toward warped B in bone directions,
stride-matched root, feet locked).

Run: ``python benchmarks/style_transfer.py [--quick] [--json out.json]``. Needs ../shared/data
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
    "paper": (dict(synthesis="paper", feet="off", dtw_feature="height", dtw_open=False), False),
    "naive": (dict(synthesis="interpolate", feet="off"), True),
    "delta": (dict(synthesis="delta", feet="floor"), False),
    "interp-lock": (dict(synthesis="interpolate", feet="lock"), False),
    "interp-feet": (dict(synthesis="interpolate", feet="floor", dtw_feature="feet"), False),
    "default": (dict(), False),
    "interp-free": (dict(synthesis="interpolate", feet="off"), False),
}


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
        "pen": max(r["floor_penetration_mm"] for r in rows),
        "jit": max(r["jitter_mm"] for r in rows) / max(ref["jitter_a_mm"], 1e-9),
        "jit_b": max(r["jitter_mm"] for r in rows) / max(ref["jitter_b_warped_mm"], ref["jitter_a_mm"], 1e-9),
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
    args = ap.parse_args(argv)
    table, everything = [], {}
    for a, b in pairs(args.quick):
        s = Session(open_motion(a), open_motion(b))
        label = f"{Path(a).stem[-12:]} vs {Path(b).stem[-14:]}"
        everything[label] = {}
        for name, (kw, naive) in VARIANTS.items():
            m = measure(s, Params(**kw), naive=naive)
            summ = summarise(m)
            everything[label][name] = {"summary": summ, "measure": m}
            table.append((label, name, summ))
    hdr = f"{'pair':30s} {'variant':7s} {'fid0':>6s} {'mono':>6s} {'min1':>6s} {'max1':>6s} {'skate':>6s} " \
          f"{'pen':>6s} {'jit':>5s} {'jit_b':>5s} {'rest':>6s} {'peaks':>5s} {'ms':>6s}  failing features"
    print(hdr)
    for label, name, s in table:
        print(f"{label:30s} {name:7s} {s['fid0']:6.1f} {s['mono']:>3d}/{s['n_feat']:<2d} {s['min1']:6.2f} {s['max1']:6.2f} "
              f"{s['skate']:6.2f} {s['pen']:6.1f} {s['jit']:5.2f} {s['jit_b']:5.2f} {s['rest']:6.1f} {s['peaks']:5.0f} "
              f"{s['ms']:6.2f}  {','.join(s['failing'])}")
    print("\nper variant over all pairs (counts of pairs meeting each target):")
    for name in VARIANTS:
        rows = [s for _, n, s in table if n == name]
        ok = lambda f: sum(1 for s in rows if f(s))  # noqa: E731
        print(f"  {name:7s} fid0<=1: {ok(lambda s: s['fid0'] <= 1)}/{len(rows)}  all features monotone & >=0.8: "
              f"{ok(lambda s: not s['failing'])}/{len(rows)}  skate<=1.1xA: {ok(lambda s: s['skate'] <= 1.1)}  "
              f"skate<=1.1x max(A, B): {ok(lambda s: s['skate_ab'] <= 1.1)}  pen<=5: {ok(lambda s: s['pen'] <= 5)}  jitter<=1.5xA: {ok(lambda s: s['jit'] <= 1.5)}  "
              f"rest<=20: {ok(lambda s: s['rest'] <= 20)}  peaks<=2: {ok(lambda s: s['peaks'] <= 2)}  "
              f"median ms: {np.median([s['ms'] for s in rows]):.2f}")
    exchange_table(pairs(args.quick))
    if args.json:
        Path(args.json).write_text(json.dumps(everything, indent=1, default=float))


def exchange_table(pair_list, levels=3):
    """What each basic motion carries: exchange level i alone (alpha = 1, default post-processing).

    Prints, per pair and level, the median share of the A->B gap over the features where A and B
    clearly differ, the number of those features moved at least a quarter of the way, and the
    level's share of A's energy.
    """
    print(f"\nexchange of one basic motion of {levels} (alpha = 1): median gap share / features moved >= 0.25 "
          f"/ energy share of the level")
    for a, b in pair_list:
        s = Session(open_motion(a), open_motion(b))
        cells = []
        for level in range(levels):
            r = s.synthesize(Params(mode="exchange", levels=levels, level=level + 1, alpha=1.0))  # levels count from 1
            shares = [v for v in r.metrics["style"]["gap_share"].values() if v is not None]
            energy = r.metrics["energy_share"][level]
            med = float(np.median(shares)) if shares else float("nan")
            moved = sum(v >= 0.25 for v in shares)
            cells.append(f"L{level + 1}: {med:5.2f} {moved}/{len(shares)} {energy:4.2f}")
        print(f"  {Path(a).stem[-12:]} vs {Path(b).stem[-14:]:16s} " + "   ".join(cells))


if __name__ == "__main__":
    main()
