"""``motionviewer sweep A B --param f --values 0,0.1,...,1``: one synthesis per value of a parameter.

As the paper's demo videos did for ``f`` in [0, 1]: ``--out sweep.mp4`` renders one clip per value
into one video, each captioned with its value; ``--plot errors.png`` draws the reconstruction error
against the parameter with the rank-K SVD bound beside it (matplotlib, off-screen); the table (or
``--json``) lists every metric per value.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from motionviewer.commands._params import add_method_options
from motionviewer.commands._params import open_pair
from motionviewer.commands.video import add_video_options, progress_bar

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse
    from motionviewer.core.pipeline import Result, Session
    from motionviewer.params import Params

log = logging.getLogger(__name__)

#: parameters a sweep may vary, and whether they are whole numbers
SWEEPABLE = {"f": False, "alpha": False, "k": True, "levels": True, "level": True, "dtw_window": True}
#: the most values one sweep runs (each is a synthesis, and a clip in the video)
MAX_VALUES = 200


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "sweep", help="run the method for a range of one parameter; video and error plot",
        description="Synthesise once per value of one parameter (e.g. --param f --values 0,0.1,...,1). "
                    "--out renders one clip per value into one video; --plot draws the reconstruction "
                    "error against the parameter with the SVD bound beside it.")
    p.add_argument("a", nargs="?", help="clip A: a .bvh/.amc file, demo:<style> or <dataset>:<clip>")
    p.add_argument("b", nargs="?", help="clip B")
    p.add_argument("--param", required=True, choices=sorted(SWEEPABLE), help="the parameter to vary")
    p.add_argument("--values", required=True, metavar="LIST",
                   help="comma-separated values; 'a,b,...,c' fills in steps of b-a up to c (e.g. 0,0.1,...,1)")
    add_method_options(p)
    p.add_argument("--params", metavar="JSON", help="inputs and the other parameters from a sidecar written by synth --out")
    p.add_argument("--out", "-o", metavar="VIDEO", help="render every value into one .mp4 or .gif")
    p.add_argument("--plot", metavar="PNG", help="plot reconstruction error and SVD bound against the parameter")
    add_video_options(p)
    p.add_argument("--json", action="store_true", help="print the metrics per value as JSON")
    p.set_defaults(func=run)


def parse_values(text: str, integer: bool = False) -> list[float]:
    """Values of ``--values``: ``"0,0.5,1"`` or ``"0,0.1,...,1"`` (arithmetic, both ends included).

    Raises
    ------
    ParameterError
        For anything that is not numbers, a step of zero or the wrong sign, or too many values.
    """
    from motionviewer.core.errors import ParameterError

    parts = [s.strip() for s in str(text).split(",") if s.strip()]
    if not parts:
        raise ParameterError("--values needs at least one value")

    def num(s):
        try:
            v = float(s)
        except ValueError:
            raise ParameterError(f"--values: {s!r} is not a number") from None
        if not math.isfinite(v):
            raise ParameterError(f"--values: {s!r} is not a finite number")
        return v

    if "..." in parts:
        i = parts.index("...")
        if i < 2 or i != len(parts) - 2 or parts.count("...") != 1:
            raise ParameterError("--values: write a range as 'first,second,...,last' (e.g. 0,0.1,...,1)")
        head = [num(s) for s in parts[:i]]
        last = num(parts[-1])
        step = head[-1] - head[-2]
        if step == 0 or (last - head[-1]) * step < 0:
            raise ParameterError(f"--values: the step {step:g} never reaches {last:g}")
        n = int(math.floor((last - head[-1]) / step + 1e-9))
        if n + len(head) > MAX_VALUES:
            raise ParameterError(f"--values: {n + len(head)} values; at most {MAX_VALUES}")
        values = head + [head[-1] + step * (j + 1) for j in range(n)]
        # 0.1 steps accumulate float error: round to the precision the user wrote
        digits = max((len(s.split(".")[1]) if "." in s else 0) for s in parts if s != "...")
        values = [round(v, digits + 2) for v in values]
        if abs(values[-1] - last) > 1e-9 * max(1.0, abs(last)):
            values.append(last)
    else:
        values = [num(s) for s in parts]
    if len(values) > MAX_VALUES:
        raise ParameterError(f"--values: {len(values)} values; at most {MAX_VALUES}")
    if integer:
        bad = [v for v in values if v != int(v)]
        if bad:
            raise ParameterError(f"--values: this parameter takes whole numbers, got {bad[0]:g}")
        values = [int(v) for v in values]
    return values


def run_sweep(session: Session, base: Params, param: str, values: Sequence[float],
              progress: Callable[[int, int], object] | None = None) -> list[Result]:
    """Synthesise once per value; every value is validated before the first (slow) run.

    Returns
    -------
    list of pipeline Result
    """
    from motionviewer.core.errors import ParameterError

    if param not in SWEEPABLE:
        raise ParameterError(f"cannot sweep {param!r}; sweepable: {', '.join(sorted(SWEEPABLE))}")
    plist = []
    for v in values:
        changes = {param: v}
        if param == "level" and base.mode != "exchange":
            raise ParameterError("sweeping level needs --mode exchange")
        if param == "levels" and base.level > v:
            changes["level"] = 1  # basic motions count from 1
        plist.append(base.replace(**changes).validate())
    results = []
    for i, p in enumerate(plist):
        results.append(session.synthesize(p))
        if progress is not None:
            progress(i + 1, len(plist))
    return results


def sweep_records(results: Sequence[Result], param: str) -> list[dict[str, Any]]:
    """One JSON-ready record per value: the value, then every metric."""
    from motionviewer.core.io.export import to_jsonable

    out = []
    for r in results:
        rec = {"value": getattr(r.params, param)}
        rec.update({k: v for k, v in r.metrics.items() if k not in ("matching", "joints")})
        out.append(to_jsonable(rec))
    return out


def plot_errors(path: str | os.PathLike[str], records: Sequence[Mapping[str, Any]], param: str,
                title: str = "") -> None:
    """Reconstruction error of A and B against the swept parameter, each with its SVD bound.

    Written with matplotlib's Agg canvas (no display, no pyplot state) through a temporary file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from motionviewer.core.io.atomic import atomic_path

    x = [r["value"] for r in records]
    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(x, [r["rmse_mm"] for r in records], "o-", color="#1f6fd1", label="A: reconstruction RMSE")
    ax.plot(x, [r["svd_bound_mm"] for r in records], "--", color="#1f6fd1", alpha=0.7, label="A: rank-K SVD bound")
    if all("rmse_b_mm" in r for r in records):
        ax.plot(x, [r["rmse_b_mm"] for r in records], "s-", color="#e0521c", label="B: reconstruction RMSE")
        ax.plot(x, [r["svd_bound_b_mm"] for r in records], "--", color="#e0521c", alpha=0.7, label="B: rank-K SVD bound")
    ax.set_xlabel(param)
    if all(isinstance(v, int) for v in x):
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("error (mm)")
    ys = [r[k] for r in records for k in ("rmse_mm", "svd_bound_mm") if r.get(k)]
    if ys and min(ys) > 0 and max(ys) / min(ys) > 20:
        from matplotlib.ticker import FuncFormatter

        ax.set_yscale("log")  # f = 0 is 20x the rest: a linear axis would flatten every other value
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        # label the 2s, 3s and 5s between the powers of ten, not every minor tick (they would collide)
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "235" else ""))
    else:
        ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")


def run(args: argparse.Namespace) -> int:
    from motionviewer.core.errors import ParameterError
    from motionviewer.core.pipeline import Session
    from motionviewer.export.video import check_output, params_caption, parse_size, sweep_video

    values = parse_values(args.values, integer=SWEEPABLE[args.param])
    size = parse_size(args.size)
    if args.out:
        check_output(args.out, size, args.fps, args.frames)
    if args.plot and not str(args.plot).lower().endswith(".png"):
        raise ParameterError(f"--plot writes a PNG: give a name ending in .png, got {args.plot!r}")
    ma, mb, base, inputs, user = open_pair(args)
    from motionviewer.core.io.atomic import check_outputs

    check_outputs([args.out, args.plot], [inputs["a"], inputs["b"], args.mapping, args.params])
    if args.out and args.plot:
        check_outputs([args.out], [args.plot])
    session = Session(ma, mb, user_mapping=user)
    results = run_sweep(session, base, args.param, values)
    records = sweep_records(results, args.param)
    written: dict[str, Any] = {}
    if args.plot:
        plot_errors(args.plot, records, args.param, title=sweep_title(inputs, base, args.param))
        written["plot"] = str(args.plot)
    if args.out:
        progress, close = progress_bar(args.show_progress, args.out)
        try:
            info = sweep_video(args.out, results, args.param, size=size, fps=args.fps, frames=args.frames,
                               progress=progress, trails=args.trails)
        finally:
            close()
        written["video"] = info
    if args.json:
        print(json.dumps({"param": args.param, "inputs": inputs, "params": base.as_dict(), "values": records,
                          "written": written}, indent=2))
        return 0
    print(f"{inputs['a']}  +  {inputs['b']}: varying {args.param} ({params_caption(base)} otherwise)")
    print(f"  {args.param:>10}  {'to A mm':>8}  {'to B mm':>8}  {'A rec mm':>8}  {'SVD mm':>7}  {'ratio':>6}  {'nnz':>6}  "
          f"{'bone mm':>8}  {'skate mm':>8}")
    for r in records:
        print(f"  {r['value']:>10g}  {r.get('distance_to_a_mm', float('nan')):8.1f}  "
              f"{r.get('distance_to_b_mm', float('nan')):8.1f}  {r['rmse_mm']:8.2f}  {r['svd_bound_mm']:7.2f}  "
              f"{_ratio(r['ratio_to_svd_bound'], 6)}  {r['nnz_fraction']:6.3f}  {r['bone_error_before_mm']:8.2f}  "
              f"{r['foot_skate_mm']:8.2f}")
    if "plot" in written:
        print(f"  wrote {written['plot']}")
    if "video" in written:
        v = written["video"]
        print(f"  wrote {v['path']}: {v['n_frames']} frames at {v['fps']:g} fps")
    return 0


def sweep_title(inputs: Mapping[str, str], base: Params, param: str) -> str:
    """``normal_001 + old_001: f varies (blend alpha=0.5 k=10)``: the clips and the fixed parameters."""
    import os

    from motionviewer.export.video import short_names

    def stem(spec):
        return os.path.splitext(os.path.basename(spec))[0] if os.path.exists(spec) else spec

    a, b = short_names(stem(inputs["a"]), stem(inputs["b"]))
    fixed = {"alpha": f"alpha={base.alpha:g}", "k": f"k={base.k}", "f": f"f={base.f:g}"}
    fixed.pop(param, None)
    return f"{a} + {b}: {param} varies ({base.mode} {' '.join(fixed.values())})"


def _ratio(value, width=0) -> str:
    """``1.23x``, or ``n/a`` when the SVD bound is zero (k components reproduce the clip exactly,
    e.g. k at least the number of frames): the ratio is then undefined, stored as null."""
    text = "n/a" if value is None else f"{value:.2f}" + ("" if width else "x")
    return text.rjust(width)
