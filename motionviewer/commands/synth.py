"""``motionviewer synth A B``: run the whole method headless and print its metrics."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TextIO

from motionviewer.commands._output import add_output_options, output_kwargs, report_fixed_length
from motionviewer.commands._params import add_method_options, open_pair

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "synth", help="synthesise a motion from two clips and print the metrics",
        description="Run the whole pipeline on clips A (timing, trajectory, bone lengths) and B (style): "
                    "pre-processing, DTW, sparse decomposition, blend or exchange, bone-length restoration.")
    p.add_argument("a", nargs="?", help="clip A: a .bvh/.amc file, demo:<style> or <dataset>:<clip>")
    p.add_argument("b", nargs="?", help="clip B")
    add_method_options(p)
    p.add_argument("--params", metavar="JSON", help="take inputs and parameters from a sidecar written by --out "
                   "(options given on the command line override it)")
    p.add_argument("--out", "-o", metavar="FILE", help="write the synthesised motion (.npz, .csv, .bvh or .glb) and a "
                   "FILE.json sidecar with every parameter and metric")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON (a stable interface)")
    add_output_options(p)
    p.set_defaults(func=run)


def print_metrics(rec: Mapping[str, Any], out: TextIO | None = None) -> None:
    out = sys.stdout if out is None else out
    p = rec["params"]
    print(f"{rec['inputs'].get('a')}  +  {rec['inputs'].get('b')}", file=out)
    print(f"  mode {p['mode']}  alpha {p['alpha']:g}  k {p['k']}  f {p['f']:g}  levels {p['levels']}"
          + (f"  level {p['level']}" if p["mode"] == "exchange" else "") + f"  reading {p['reading']}"
          + f"  synthesis {p.get('synthesis', 'paper')}  feet {p.get('feet', 'off')}", file=out)
    print(f"  frames           {rec['n_frames']} at {rec['fps']:g} fps on {len(rec['joints'])} joints"
          + (f" (absent: {', '.join(rec['absent_joints'])})" if rec["absent_joints"] else ""), file=out)
    if "distance_to_a_mm" in rec:
        print(f"  result           {rec['distance_to_a_mm']:.1f} mm from A, {rec['distance_to_b_mm']:.1f} mm from B "
              f"(mean joint distance of the poses)", file=out)
    print(f"  A reconstructed  {rec['rmse_mm']:.2f} mm RMSE by its basic motions, {_ratio(rec['ratio_to_svd_bound'])} the "
          f"SVD bound ({rec['svd_bound_mm']:.2f} mm); does not change with alpha", file=out)
    print(f"  sparsity         {rec['nnz_fraction']:.3f} of C non-zero ({rec['joint_fraction']:.3f} of joint groups)", file=out)
    print(f"  bone error       {rec['bone_error_before_mm']:.2f} mm before restoration, "
          f"{rec['bone_error_after_mm']:.2g} mm after", file=out)
    print(f"  foot skating     {rec['foot_skate_mm']:.2f} mm/frame (before restoration "
          f"{rec['foot_skate_before_mm']:.2f}, clip A {rec['foot_skate_a_mm']:.2f})", file=out)
    if "floor_penetration_mm" in rec:
        print(f"  feet             {rec['floor_penetration_mm']:.1f} mm below A's floor at most; jitter "
              f"{rec['jitter_mm']:.2f} mm (clip A {rec['jitter_a_mm']:.2f})", file=out)
    style = rec.get("style")
    if style:
        shares = [f"{k} {v:.2f}" for k, v in style["gap_share"].items() if v is not None]
        print("  style (share of the A->B gap)  " + (", ".join(shares) if shares else "A and B do not differ clearly"),
              file=out)
    if rec.get("skating_mm") is not None:
        print(f"  skating          {rec['skating_mm']:.2f} mm/frame near the floor (clip A {rec['skating_a_mm']:.2f}, "
              f"clip B {rec['skating_b_mm']:.2f}; speed weighted by nearness to the floor, at 30 fps)", file=out)
    print_style_components(rec.get("style_components"), out)
    print(f"  DTW cost         {rec['dtw_cost']:.4g}", file=out)
    print(f"  iterations       {rec['n_iter']} ({'converged' if rec['converged'] else 'hit the cap'})", file=out)
    t = rec["timings_ms"]
    print("  timings (ms)     " + ", ".join(f"{k} {v:.1f}" for k, v in t.items()), file=out)


def print_style_components(sc: Mapping[str, Any] | None, out: TextIO | None = None, most: int = 4) -> None:
    """One line per basic motion of the style (``style_components``; the difference synthesis only)."""
    out = sys.stdout if out is None else out
    if not sc:
        return
    carried = sc["carried"]
    said = "all" if len(carried) == len(sc["levels"]) else (", ".join(map(str, carried)) or "none")
    print(f"  style's basic motions  {100 * sc['captured']:.1f}% of the A->B difference in {len(sc['levels'])}; "
          f"carried: {said} ({100 * sc['captured_carried']:.1f}%)", file=out)
    for lv in sc["levels"]:
        moved = sorted(((v, k) for k, v in lv["feature_shares"].items() if v is not None), key=lambda x: -abs(x[0]))
        feats = ", ".join(f"{k} {v:.2f}" for v, k in moved[:most]) or "no clear gait feature"
        mark = "*" if lv["level"] in carried else " "
        print(f"   {mark}{lv['level']:>2d} {100 * lv['energy_share']:5.1f}%  {feats}  |  {len(lv['components'])} "
              f"components on {', '.join(lv['joints']) or 'no joint'}", file=out)
    if sc.get("note"):
        print(f"  note             {sc['note']}", file=out)


def run(args: argparse.Namespace) -> int:
    from motionviewer.core.pipeline import Session

    t_start = time.perf_counter()
    ma, mb, params, inputs, user = open_pair(args)
    t_load = (time.perf_counter() - t_start) * 1e3
    if args.out:
        from motionviewer.core.io.atomic import check_outputs
        from motionviewer.core.io.export import sidecar_path

        # before the work: --out must never replace a clip, the mapping or (for the motion) the
        # --params file; the sidecar may replace --params, the record of the same output
        check_outputs([args.out], [inputs["a"], inputs["b"], args.mapping, args.params])
        check_outputs([sidecar_path(args.out)], [inputs["a"], inputs["b"], args.mapping])
    result = Session(ma, mb, user_mapping=user).synthesize(params)
    timings = {"load": t_load, **result.timings_ms}
    from motionviewer.core.io.export import result_record

    rec = result_record(result, inputs)
    rec["timings_ms"] = {k: round(v, 3) for k, v in timings.items()}
    if args.out:
        from motionviewer.core.io.export import save_motion

        t0 = time.perf_counter()
        out_kw = output_kwargs(args)
        save_motion(result.motion, args.out, sidecar=rec, **out_kw)
        report_fixed_length(result.motion, args.out, out_kw.get("stretch", False))
        rec["timings_ms"]["write"] = round((time.perf_counter() - t0) * 1e3, 3)
        rec["out"] = str(args.out)
    rec["timings_ms"]["total"] = round((time.perf_counter() - t_start) * 1e3, 3)
    if args.json:
        print(json.dumps(rec, indent=2))
    else:
        print_metrics(rec)
        if args.out:
            print(f"  wrote            {args.out} (+ {args.out}.json){_file_joints(result.motion, args.out)}")
    return 0


def _file_joints(motion, out) -> str:
    """What the written file holds where it is not the canonical joints themselves (a BVH adds the
    zero-length helpers that aim the collar and hip bones), so ``info`` of it says the same."""
    if str(out).lower().endswith(".bvh"):
        from motionviewer.core.io.bvh_export import bvh_joint_counts

        n, ends = bvh_joint_counts(motion)
        if n != len(motion.joint_names):
            return (f"; {len(motion.joint_names)} joints, in the file {n} (+{ends} end sites) with the "
                    f"{n - len(motion.joint_names)} zero-length helpers that aim the collar and hip bones")
    return ""


def _ratio(value, width=0) -> str:
    """``1.23x``, or ``n/a`` when the SVD bound is zero (k components reproduce the clip exactly,
    e.g. k at least the number of frames): the ratio is then undefined, stored as null."""
    text = "n/a" if value is None else f"{value:.2f}" + ("" if width else "x")
    return text.rjust(width)
