"""The ``ndm`` command: single-case access to the same functions the workflow rules call.

Bad input ends with one line on stderr naming the file and the fix, exit status 2, and no output file.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Callable

from ndm.anatomy import LabelMap
from ndm.errors import InputError

COMMANDS: dict[str, Callable[[argparse.Namespace], None]] = {}


def command(name: str):
    def register(fn: Callable[[argparse.Namespace], None]) -> Callable[[argparse.Namespace], None]:
        COMMANDS[name] = fn
        return fn
    return register


def _labels(text: str) -> LabelMap:
    try:
        return LabelMap.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


@command("synth")
def _synth(args: argparse.Namespace) -> None:
    from ndm.prepare.synthetic import generate_cohort

    sheet = generate_cohort(Path(args.out), n=args.n, seed=args.seed, population=args.population)
    print(sheet)


@command("mesh")
def _mesh(args: argparse.Namespace) -> None:
    from ndm.prepare.ground_truth import write_ground_truth

    surfaces = write_ground_truth(args.mask, args.labels, Path(args.out))
    for name, mesh in surfaces.items():
        print(f"{Path(args.out) / (name + '.vtp')}: {mesh.n_points} vertices, {mesh.n_cells} faces")


@command("slice")
def _slice(args: argparse.Namespace) -> None:
    from ndm.prepare.slicing import slice_subject

    planes = args.planes or str(Path(args.out).with_suffix(".planes.json"))
    slice_subject(args.mask, args.labels, args.out, planes, n_points=args.points, seed=args.seed,
                  misalignment_mm=args.misalignment_mm)
    print(args.out)


@command("normalise")
def _normalise(args: argparse.Namespace) -> None:
    from ndm.prepare.model_inputs import write_model_inputs

    frame = write_model_inputs(args.points, args.out, args.frame or str(Path(args.out).with_suffix(".json")),
                               gt_dir=args.gt)
    print(json.dumps(frame.to_json(), indent=2))


@command("import-gp")
def _import_gp(args: argparse.Namespace) -> None:
    from ndm.io.gp import import_gp

    out = Path(args.out)
    points = import_gp(args.gpfile, args.slices, out, args.planes or out.with_suffix(".planes.json"),
                       args.landmarks or out.with_suffix(".landmarks.csv"))
    counts = points.groupby(["surface", "view"]).size()
    print(f"{out}: {len(points)} points; " + ", ".join(f"{s}/{v} {n}" for (s, v), n in counts.items()))


def _resolution(text: str) -> tuple[int, int]:
    n_u, sep, n_v = text.lower().partition("x")
    if not sep or not n_u.isdigit() or not n_v.isdigit() or int(n_u) < 2 or int(n_v) < 3:
        raise argparse.ArgumentTypeError(f"resolution '{text}' must look like 50x100 (u-rows x v-columns)")
    return int(n_u), int(n_v)


@command("reconstruct")
def _reconstruct(args: argparse.Namespace) -> None:
    from ndm.reconstruct import reconstruct
    from ndm.refine import RefineSettings

    refine = RefineSettings(steps=args.refine_steps, lr=args.refine_lr)
    result = reconstruct(args.points, args.model, Path(args.out), resolution=args.resolution, refine=refine,
                         seed=args.seed, planes_json=args.planes)
    for surface, mesh in result.meshes.items():
        print(f"{Path(args.out) / (surface + '.vtp')}: {mesh.n_points} vertices, {mesh.n_cells} faces")


@command("metrics")
def _metrics(args: argparse.Namespace) -> None:
    from ndm.evaluate.metrics import mesh_metrics
    from ndm.io.mesh import load_mesh

    result = mesh_metrics(load_mesh(args.pred), load_mesh(args.gt), n_points=args.points, seed=args.seed)
    print(json.dumps({k: float(v) for k, v in result.items()}))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ndm", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("synth", help="generate a synthetic HR cohort (NIfTI masks, sheet, truth JSON)")
    p.add_argument("--n", type=int, required=True, help="number of subjects")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--population", default="normal", help="population preset (normal, dilated)")
    p.add_argument("--out", required=True, help="output folder")

    labels_help = "label numbers, e.g. lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=4"
    p = sub.add_parser("mesh", help="ground-truth meshes lv_endo/lv_epi/rv.vtp from a label map")
    p.add_argument("mask")
    p.add_argument("--labels", type=_labels, required=True, help=labels_help)
    p.add_argument("--out", required=True, help="output folder")

    p = sub.add_parser("slice", help="slice a label map at 10 SAX + 3 LAX planes into a sparse labelled cloud")
    p.add_argument("mask")
    p.add_argument("--labels", type=_labels, required=True, help=labels_help)
    p.add_argument("--out", required=True, help="output CSV (x,y,z,surface,view,plane)")
    p.add_argument("--planes", help="output JSON of the planes (default: OUT with .planes.json)")
    p.add_argument("--points", type=int, default=1200, help="total points after farthest point sampling")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--misalignment-mm", type=float, default=0.0, help="random in-plane shift per plane")

    p = sub.add_parser("normalise", help="normalise a sparse cloud into the model frame")
    p.add_argument("points", help="sparse cloud CSV")
    p.add_argument("--out", required=True, help="output .npz")
    p.add_argument("--frame", help="output frame JSON (default: OUT with .json)")
    p.add_argument("--gt", help="folder of ground-truth meshes to normalise with the same frame")
    p = sub.add_parser("reconstruct", help="reconstruct the three surfaces from a sparse cloud with a trained model")
    p.add_argument("points", help="sparse cloud CSV in world mm (any size, any scanner orientation)")
    p.add_argument("--model", required=True, help="model.pt written by the workflow")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resolution", type=_resolution, help="u-rows x v-columns of every surface, e.g. 100x200")
    p.add_argument("--planes", help="planes JSON of the cloud (its SAX normal then gives the long axis)")
    p.add_argument("--refine-steps", type=int, default=0,
                   help="test-time refinement steps on the input cloud (default 0: the forward pass only; 100 "
                        "takes about 10 s)")
    p.add_argument("--refine-lr", type=float, default=0.05, help="Adam learning rate of the refinement")
    p.add_argument("--seed", type=int, default=0)

    p = sub.add_parser("metrics", help="CD, EMD, P2F, NC, ENF, SI, HD95 of a predicted mesh against a ground truth")
    p.add_argument("pred", help="predicted mesh (mm)")
    p.add_argument("gt", help="ground-truth mesh (mm)")
    p.add_argument("--points", type=int, default=3000, help="area-uniform samples per mesh")
    p.add_argument("--seed", type=int, default=0)

    p = sub.add_parser("import-gp", help="convert a biv-me guide-point file to the sparse-cloud CSV")
    p.add_argument("gpfile", help="GPFile_NNN.txt")
    p.add_argument("--slices", help="SliceInfoFile.txt (slice orientations; the SAX normal is the long axis)")
    p.add_argument("--out", required=True, help="output CSV (x,y,z,surface,view,plane; world mm)")
    p.add_argument("--planes", help="output planes JSON (default: OUT with .planes.json)")
    p.add_argument("--landmarks", help="output CSV of apex, valve, insert and RV epicardial points "
                                       "(default: OUT with .landmarks.csv)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        COMMANDS[args.command](args)
    except InputError as err:
        print(f"ndm {args.command}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
