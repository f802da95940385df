"""``motionviewer video A B --out walk.mp4``: A, B and the synthesised walk side by side, as MP4 or GIF."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from motionviewer.commands._params import add_method_options, open_pair

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "video", help="render A, B and the synthesised motion side by side to MP4 or GIF",
        description="Synthesise from clips A and B and render the three skeletons side by side "
                    "off-screen, with a caption of the parameters, into an MP4 (H.264) or a GIF. "
                    "The file is written atomically: an interrupted export leaves no partial file.")
    p.add_argument("a", nargs="?", help="clip A: a .bvh/.amc file, demo:<style> or <dataset>:<clip>")
    p.add_argument("b", nargs="?", help="clip B")
    p.add_argument("--out", "-o", required=True, metavar="FILE", help="video to write (.mp4 or .gif)")
    add_method_options(p)
    p.add_argument("--params", metavar="JSON", help="inputs and parameters from a sidecar written by synth --out")
    add_video_options(p)
    p.add_argument("--b-timing", dest="b_timing", choices=["warped", "own"], default="warped",
                   help="show B in A's timing (DTW-warped, default) or in its own")
    p.add_argument("--no-sidecar", dest="sidecar", action="store_false",
                   help="do not write FILE.json (the parameters, inputs and metrics; synth --params reads it)")
    p.add_argument("--json", action="store_true", help="print what was written as JSON")
    p.set_defaults(func=run)


def add_video_options(p: argparse.ArgumentParser) -> None:
    """``--size``, ``--fps``, ``--frames``, ``--no-trails``, ``--no-progress`` (shared with sweep)."""
    g = p.add_argument_group("video")
    g.add_argument("--size", default="1200x450", metavar="WxH", help="video size in pixels (default 1200x450)")
    g.add_argument("--fps", type=float, help="output frames per second, 1-120 (default: the clips' 30)")
    g.add_argument("--frames", type=int, metavar="N", help="stop after N frames (per value in a sweep)")
    g.add_argument("--no-trails", dest="trails", action="store_false", help="do not draw the ankles' trails")
    g.add_argument("--no-progress", dest="show_progress", action="store_false", help="no progress bar")


def progress_bar(enabled: bool, desc: str) -> tuple[Callable[[int, int], bool] | None, Callable[[], None]]:
    """A ``progress(done, total)`` callback drawing a tqdm bar on stderr, and a closer."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    state: dict[str, Any] = {}

    def progress(done, total):
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = tqdm(total=total, desc=desc, unit="frame", leave=True)
        bar.update(done - bar.n)
        if done >= total:  # drawn now: tqdm skips updates within mininterval, so the last shown was 239/240
            bar.refresh()
        return True

    def close():
        if "bar" in state:
            state["bar"].close()

    return progress, close


def run(args: argparse.Namespace) -> int:
    from motionviewer.core.pipeline import Session
    from motionviewer.export.video import check_output, parse_size, synthesis_video

    size = parse_size(args.size)
    check_output(args.out, size, args.fps, args.frames)  # fail on a bad name before the slow part
    ma, mb, params, inputs, user = open_pair(args)
    from motionviewer.core.io.atomic import check_outputs

    check_outputs([args.out], [inputs["a"], inputs["b"], args.mapping, args.params])
    if args.sidecar:
        check_outputs([args.out + ".json"], [inputs["a"], inputs["b"], args.mapping])
    result = Session(ma, mb, user_mapping=user).synthesize(params)
    progress, close = progress_bar(args.show_progress, args.out)
    try:
        info = synthesis_video(args.out, result, b_timing=args.b_timing, size=size, fps=args.fps,
                               frames=args.frames, progress=progress, trails=args.trails)
    finally:
        close()
    info["inputs"] = inputs
    info["params"] = params.as_dict()
    if args.sidecar:
        # the same record synth --out writes, so `synth --params walk.mp4.json` rebuilds the result
        from motionviewer.core.io.export import result_record
        from motionviewer.core.io.export import write_sidecar

        rec = result_record(result, inputs)
        rec["video"] = {k: info[k] for k in ("n_frames", "fps", "size")}
        info["sidecar"] = write_sidecar(args.out, rec)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"{info['path']}: {info['n_frames']} frames at {info['fps']:g} fps, {size[0]}x{size[1]} "
              f"(render {info['render_ms']:.0f} ms, encode {info['encode_ms']:.0f} ms per frame)")
    return 0
