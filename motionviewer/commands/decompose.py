"""``motionviewer decompose FILE``: sparse decomposition of one clip and its reconstruction metrics."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from motionviewer.commands._output import add_output_options, output_kwargs, report_fixed_length
from motionviewer.commands._params import add_method_options, load_user_mapping, params_from_args

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("decompose", help="decompose one clip into sparse components and basic motions",
                       description="Decompose one clip X = sum_i W_i C_i and report the reconstruction error "
                                   "against the rank-K SVD bound, sparsity, bone and foot-skating errors.")
    p.add_argument("file", help="a .bvh/.amc file, demo:<style> or <dataset>:<clip>")
    add_method_options(p, synthesis=False)
    p.add_argument("--out", "-o", metavar="FILE", help="write the decomposition and its reconstruction to FILE.npz "
                   "(per level W, C, core components and energies, the normaliser, joint names and parameters, "
                   "beside the reconstructed positions; read back by motionviewer.core.io.load_decomposition or "
                   "numpy.load), or the reconstruction alone to .csv, .bvh or .glb; and a FILE.json sidecar")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    add_output_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from motionviewer.core.decomposition import joint_energy
    from motionviewer.core.io.export import to_jsonable
    from motionviewer.core.pipeline import decompose_clip
    from motionviewer.sources import open_motion

    params = params_from_args(args)
    if args.out:
        from motionviewer.core.io.atomic import check_outputs
        from motionviewer.core.io.export import sidecar_path

        check_outputs([args.out, sidecar_path(args.out)], [args.file, getattr(args, "mapping", None)])
    res = decompose_clip(open_motion(args.file), params, load_user_mapping(args))
    rec = dict(res.metrics)
    rec.pop("dtw_cost", None)  # one clip: no alignment runs (the pipeline's record keeps the key for synth's)
    names = res.motion.joint_names
    rec["levels_detail"] = [
        {"n_iter": d.n_iter, "converged": d.converged, "nnz_fraction": d.nnz_fraction,
         "components": [[names[j] for j in (e > 0).nonzero()[0]] for e in joint_energy(d.C)]}
        for d in res.basic_motions.levels]
    rec["params"] = {k: v for k, v in params.as_dict().items()
                     if k in ("k", "f", "levels", "thresholding", "weights", "solver", "step", "init", "max_iter",
                              "tol", "fps")}
    rec["inputs"] = {"file": str(args.file)}
    rec["timings_ms"] = {k: round(v, 3) for k, v in res.timings_ms.items()}
    wrote = None
    if args.out:
        wrote = _write(args, res, params, to_jsonable(rec))
    rec = to_jsonable(rec)
    if args.json:
        print(json.dumps(rec, indent=2))
        return 0
    print(f"{args.file}: {rec['n_frames']} frames at {rec['fps']:g} fps on {len(rec['joints'])} joints")
    print(f"  k {params.k}  f {params.f:g}  levels {params.levels}  ({params.thresholding} thresholding, {params.weights} weights)")
    print(f"  reconstruction   {rec['rmse_mm']:.2f} mm RMSE, {_ratio(rec['ratio_to_svd_bound'])} the SVD bound ({rec['svd_bound_mm']:.2f} mm)")
    print(f"  sparsity         {rec['nnz_fraction']:.3f} of C non-zero")
    print(f"  bone error       {rec['bone_error_before_mm']:.2f} mm before restoration, {rec['bone_error_after_mm']:.2g} mm after")
    print(f"  foot skating     {rec['foot_skate_mm']:.2f} mm/frame (input {rec['foot_skate_input_mm']:.2f})")
    print(f"  iterations       {rec['n_iter']}; energy share per level " + ", ".join(f"{x:.3f}" for x in rec["energy_share"]))
    for i, lv in enumerate(rec["levels_detail"]):
        print(f"  level {i + 1}: " + "; ".join("+".join(c) if c else "-" for c in lv["components"]))
    if wrote:
        print(f"  wrote            {wrote}")
    return 0


def _decomposition_file(res, params):
    """The :class:`~motionviewer.core.io.decomposition_file.DecompositionFile` of a decomposed clip."""
    import numpy as np

    from motionviewer.core.io.decomposition_file import DecompositionFile
    from motionviewer.core.synthesis import core_components

    levels = res.basic_motions.levels
    cores = [core_components(d.C) for d in levels]
    energy = np.full((len(levels), max(len(d.energy) for d in levels)), np.nan)
    for row, d in zip(energy, levels):
        row[:len(d.energy)] = d.energy
    return DecompositionFile(
        W=np.stack([d.W for d in levels]), C=np.stack([d.C for d in levels]), core=np.stack([c[0] for c in cores]),
        basis=np.stack([c[1] for c in cores]), energy=energy, n_iter=np.array([d.n_iter for d in levels]),
        converged=np.array([d.converged for d in levels]), energy_share=np.asarray(res.basic_motions.energy_share),
        residual=res.basic_motions.residual, mean_pose=res.normaliser.mean, std=float(res.normaliser.std),
        joint_names=tuple(res.motion.joint_names), fps=float(params.fps), params=params.as_record())


def _write(args, res, params, sidecar) -> str:
    """Write ``--out`` and its sidecar; returns what the text output says was written."""
    from motionviewer.core.io.export import save_motion

    out_kw = output_kwargs(args)
    if str(args.out).lower().endswith(".npz"):
        from motionviewer.core.io.decomposition_file import save_decomposition

        data = _decomposition_file(res, params)
        save_decomposition(args.out, data, res.reconstruction, sidecar=sidecar,
                           **{k: out_kw[k] for k in ("unit", "up", "forward")})
        m, F, K = data.W.shape
        return (f"{args.out} (+ {args.out}.json): the decomposition, {m} level{'s' if m > 1 else ''} of W ({F} x {K}), "
                f"C ({K} x {data.C.shape[2]}), core components and basis, energies; the normaliser (mean_pose, std), "
                f"decomposition_joints, params_json; and the reconstruction as a motion (positions); "
                f"read it with motionviewer.core.io.load_decomposition or numpy.load")
    save_motion(res.reconstruction, args.out, sidecar=sidecar, **out_kw)
    report_fixed_length(res.reconstruction, args.out, out_kw.get("stretch", False))
    return f"{args.out} (+ {args.out}.json): the reconstruction (positions; .npz holds the decomposition too)"


def _ratio(value, width=0) -> str:
    """``1.23x``, or ``n/a`` when the SVD bound is zero (k components reproduce the clip exactly,
    e.g. k at least the number of frames): the ratio is then undefined, stored as null."""
    text = "n/a" if value is None else f"{value:.2f}" + ("" if width else "x")
    return text.rjust(width)
