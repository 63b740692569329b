"""The ``ndm`` command: single-case access to the same functions the workflow rules call.

Bad input ends with one line on stderr, ``ndm COMMAND: error: ...``, naming the argument or file and the fix,
exit status 2, and no output file: argument values are checked by the ``type=`` converters below before any
work starts, and the commands' own :class:`~ndm.errors.InputError` (or an ``OSError`` on a path the user gave)
is reported the same way. An input that is not heart-sized (a unit error) gets one WARNING line and still runs.

``--labels`` takes a preset (``ukbb``, ``mnms``, ``acdc``, ``mmwhs``, ``ndm``; :data:`ndm.anatomy.LABEL_PRESETS`) or
the explicit ``NAME=NUMBER,...`` form. Every command that reads a label map checks it against those numbers
(:mod:`ndm.io.label_check`): a number missing from the volume is an error naming the presets that would fit,
LV and RV numbers that look swapped get a WARNING naming the preset to use, and every other structure (atria,
vessels) is ignored as background.

The stage modules are imported inside the command functions on purpose, after the input checks that need
less: they pull in torch, pyvista, scipy and skimage, and importing them at start-up makes ``ndm --help``
take 2.5 s instead of 0.05 s (measured on the 2-core development machine).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Callable, NoReturn

from ndm.anatomy import SURFACES, LabelMap
from ndm.errors import InputError
from ndm.io.formats import DEFAULT_MESH_FORMAT, MESH_FORMATS

if TYPE_CHECKING:
    from ndm.io.nifti import LabelVolume

Handler = Callable[[argparse.Namespace], None]
COMMANDS: dict[str, Handler] = {}
#: ``ndm slice`` cuts 10 SAX + 3 LAX planes and needs at least one point per surface on each.
SLICE_PLANES = 13
SLICE_MIN_POINTS = SLICE_PLANES * len(SURFACES)
#: Seeds are unsigned 32-bit integers (numpy's legacy seeding, the widest range every stage accepts).
SEED_MAX = 2**32 - 1


def command(name: str) -> Callable[[Handler], Handler]:
    """Register the decorated function as the body of ``ndm NAME``."""
    def register(fn: Handler) -> Handler:
        COMMANDS[name] = fn
        return fn
    return register


# ---------------------------------------------------------------------------------------- argument checks

class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line, ``PROG: error: MESSAGE``, with exit status 2 (the usage
    block is left to ``--help``). Sub-command parsers inherit the class."""

    def error(self, message: str) -> NoReturn:
        one_line = message.replace("\n", " ")
        self.exit(2, f"{self.prog}: error: {one_line}\n")


def _bad(path: Path, problem: str, fix: str) -> argparse.ArgumentTypeError:
    """The argparse error for a bad path, worded as :class:`InputError` words it."""
    return argparse.ArgumentTypeError(str(InputError(path, problem, fix)))


def _integer(minimum: int, maximum: int | None = None, why: str = "") -> Callable[[str], int]:
    """A ``type=`` converter for an integer from ``minimum`` (to ``maximum``); ``why`` explains the bound."""
    bound = f">= {minimum}" if maximum is None else f"from {minimum} to {maximum}"

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"expected an integer {bound}{why}, got '{text}'")
        return value
    return convert


def _number(minimum: float, inclusive: bool) -> Callable[[str], float]:
    """A ``type=`` converter for a finite number ``>= minimum`` (``inclusive``) or ``> minimum``."""
    bound = f"{'>=' if inclusive else '>'} {minimum:g}"

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value < minimum or (value == minimum and not inclusive):
            raise argparse.ArgumentTypeError(f"expected a number {bound}, got '{text}'")
        return value
    return convert


def _input_file(text: str) -> Path:
    """An existing, readable, non-empty file."""
    path = Path(text)
    if not path.exists():
        raise _bad(path, "file not found", "check the path")
    if path.is_dir():
        raise _bad(path, "is a folder, not a file", "give the file itself")
    if not os.access(path, os.R_OK):
        raise _bad(path, "is not readable", "check its permissions")
    if path.stat().st_size == 0:
        raise _bad(path, "file is empty (0 bytes)", "give the complete file (was it written to the end?)")
    return path


def _input_folder(text: str) -> Path:
    """An existing folder."""
    path = Path(text)
    if not path.is_dir():
        raise _bad(path, "folder not found" if not path.exists() else "is a file, not a folder",
                   "give the folder the meshes are in")
    return path


def _writable(path: Path, folder: bool) -> Path:
    """``path`` if a file (``folder=False``) or folder can be created or replaced there, else the argparse error."""
    if path.exists() and path.is_dir() != folder:
        raise _bad(path, "is a folder" if path.is_dir() else "is a file",
                   f"give a {'folder' if folder else 'file'} name")
    start = path if folder else path.parent
    ancestor = next(p for p in (start, *start.parents) if p.exists())
    if not ancestor.is_dir():
        raise _bad(path, f"cannot be created: {ancestor} is a file", "choose a location inside a folder")
    try:  # a real probe: permission bits do not bind root, and some file systems refuse new entries anyway
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError:
        raise _bad(path, f"cannot be written: folder {ancestor} is not writable", "choose a writable location") from None
    return path


def _output_file(text: str) -> Path:
    """A file that can be written (its folders are created as needed)."""
    return _writable(Path(text), folder=False)


def _output_folder(text: str) -> Path:
    """A folder that can be created or written into."""
    return _writable(Path(text), folder=True)


def _is_planes(data: object) -> bool:
    """Whether ``data`` has the planes-JSON shape: ``{"planes": [{"view": ..., "normal": [x, y, z]}, ...]}``."""
    planes = data.get("planes") if isinstance(data, dict) else None
    return isinstance(planes, list) and all(
        isinstance(p, dict) and "view" in p and isinstance(p.get("normal"), list) and len(p["normal"]) == 3
        and all(isinstance(v, (int, float)) for v in p["normal"]) for p in planes)


def _planes_file(text: str) -> Path:
    """A readable planes JSON as ``ndm slice`` or ``ndm import-gp`` write it."""
    path = _input_file(text)
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        data = None
    if not _is_planes(data):
        raise _bad(path, "not a planes JSON", "pass the .planes.json written by ndm slice or ndm import-gp")
    return path


def _labels(text: str) -> LabelMap:
    """The ``--labels`` map: a preset (``ukbb``, ``acdc``, ``mnms``, ``mmwhs``, ``ndm``) or the explicit
    ``lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=4``."""
    try:
        return LabelMap.resolve(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _resolution(text: str) -> tuple[int, int]:
    """``U x V`` surface grid, at least 2 u-rows and 3 v-columns."""
    n_u, sep, n_v = text.lower().partition("x")
    if not sep or not n_u.isdigit() or not n_v.isdigit() or int(n_u) < 2 or int(n_v) < 3:
        raise argparse.ArgumentTypeError(f"expected u-rows x v-columns, at least 2x3, e.g. 100x200, got '{text}'")
    return int(n_u), int(n_v)


def _mesh_format(text: str) -> str:
    """``--format``: one of :data:`ndm.io.formats.MESH_FORMATS`."""
    if text not in MESH_FORMATS:
        raise argparse.ArgumentTypeError(f"expected {', '.join(MESH_FORMATS[:-1])} or {MESH_FORMATS[-1]}, got '{text}'")
    return text


def _alignment(text: str) -> str:
    """``--align``: one of :data:`ndm.geometry.alignment.ALIGNMENTS` (imported only when the option is given)."""
    from ndm.geometry.alignment import check_alignment

    try:
        return check_alignment(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


_positive = _integer(1)
_seed = _integer(0, SEED_MAX)


# ----------------------------------------------------------------------------------------------- commands

def _check_cloud(path: Path) -> None:
    """Warn when the cloud CSV at ``path`` is not heart-sized (a unit error); its loader's errors name the file."""
    from ndm.io.points import load_points
    from ndm.plausibility import check_cloud_extent

    check_cloud_extent(load_points(path)[["x", "y", "z"]].to_numpy(float), source=str(path))


def _checked_label_map(path: Path, labels: LabelMap) -> LabelVolume:
    """The label map at ``path`` (a :class:`~ndm.io.nifti.LabelVolume`), with a warning if not heart-sized,
    checked against ``labels`` (an error when a number is missing, a warning when LV and RV look swapped) and
    with every other structure set to background (:func:`ndm.io.label_check.checked_structures`)."""
    from ndm.io.label_check import checked_structures
    from ndm.io.nifti import load_label_map
    from ndm.plausibility import check_label_map_extent

    volume = load_label_map(path)
    check_label_map_extent(volume.data, volume.affine, source=str(path))
    return checked_structures(volume, labels)


@command("synth")
def _synth(args: argparse.Namespace) -> None:
    from ndm.prepare.synthetic import POPULATIONS, generate_cohort

    if args.population not in POPULATIONS:
        raise InputError(None, f"--population '{args.population}' is not a preset",
                         f"choose one of {', '.join(POPULATIONS)}")
    sheet = generate_cohort(args.out, n=args.n, seed=args.seed, population=args.population)
    print(sheet)


@command("mesh")
def _mesh(args: argparse.Namespace) -> None:
    volume = _checked_label_map(args.mask, args.labels)
    from ndm.prepare.ground_truth import write_ground_truth

    surfaces = write_ground_truth(volume, args.labels, args.out)
    for name, mesh in surfaces.items():
        print(f"{args.out / (name + '.vtp')}: {mesh.n_points} vertices, {mesh.n_cells} faces")


@command("slice")
def _slice(args: argparse.Namespace) -> None:
    volume = _checked_label_map(args.mask, args.labels)
    from ndm.prepare.slicing import slice_subject

    planes = args.planes or args.out.with_suffix(".planes.json")
    slice_subject(volume, args.labels, args.out, planes, n_points=args.points, seed=args.seed,
                  misalignment_mm=args.misalignment_mm)
    print(args.out)


@command("normalise")
def _normalise(args: argparse.Namespace) -> None:
    _check_cloud(args.points)
    from ndm.prepare.model_inputs import write_model_inputs

    frame = write_model_inputs(args.points, args.out, args.frame or args.out.with_suffix(".json"), gt_dir=args.gt)
    print(json.dumps(frame.to_json(), indent=2))


@command("import-gp")
def _import_gp(args: argparse.Namespace) -> None:
    from ndm.io.gp import import_gp
    from ndm.plausibility import check_cloud_extent

    out = args.out
    points = import_gp(args.gpfile, args.slices, out, args.planes or out.with_suffix(".planes.json"),
                       args.landmarks or out.with_suffix(".landmarks.csv"))
    check_cloud_extent(points[["x", "y", "z"]].to_numpy(float), source=str(args.gpfile))
    counts = points.groupby(["surface", "view"]).size()
    report = points.attrs["import"]
    print(f"{out}: {len(points)} points; " + ", ".join(f"{s}/{v} {n}" for (s, v), n in counts.items())
          + f"; {report['duplicates_removed']} exact duplicate row(s) removed; biventricular epicardium "
          + ", ".join(f"{part} {n}" for part, n in report["epicardium"].items()))


@command("import-stack")
def _import_stack(args: argparse.Namespace) -> None:
    from ndm.io.stack import import_stack
    from ndm.plausibility import check_cloud_extent

    planes = args.planes or args.out.with_suffix(".planes.json")
    cloud = import_stack(args.sax, args.lax, args.labels, args.out, planes, lax_labels=args.lax_labels)
    check_cloud_extent(cloud[["x", "y", "z"]].to_numpy(float), source=str(args.sax))
    simpson = json.loads(planes.read_text())["stack"]["simpson"]
    counts = cloud.groupby(["surface", "view"]).size()
    print(f"{args.out}: {len(cloud)} points; " + ", ".join(f"{s}/{v} {n}" for (s, v), n in counts.items())
          + "; Simpson's volumes " + ", ".join(f"{name[:-3]} {simpson[name]:.1f} mL" for name in simpson
                                                if name.endswith("_ml")))


def _print_meshes(meshes: dict, out: Path, mesh_format: str) -> None:
    """One line per written surface: its VTP path, sizes and, for another ``--format``, the extra file."""
    for surface, mesh in meshes.items():
        extra = f" (and {out / f'{surface}.{mesh_format}'})" if mesh_format != DEFAULT_MESH_FORMAT else ""
        print(f"{out / (surface + '.vtp')}: {mesh.n_points} vertices, {mesh.n_cells} faces{extra}")


@command("reconstruct")
def _reconstruct(args: argparse.Namespace) -> None:
    _check_cloud(args.points)
    from ndm.reconstruct import reconstruct
    from ndm.refine import RefineSettings

    refine = (RefineSettings.recommended() if args.refine
              else RefineSettings(steps=args.refine_steps, lr=args.refine_lr, passes=args.passes, align=args.align))
    if args.model is None:
        from ndm.pretrained import shipped_model
        args.model = shipped_model()
    result = reconstruct(args.points, args.model, args.out, resolution=args.resolution, refine=refine,
                         seed=args.seed, planes_json=args.planes, mesh_format=args.format)
    _print_meshes(result.meshes, args.out, args.format)


@command("fit")
def _fit(args: argparse.Namespace) -> None:
    _check_cloud(args.points)
    from ndm.baselines.fit import FitSettings, fit_cloud
    from ndm.reconstruct import read_cloud, write_reconstruction

    cloud, long_axis = read_cloud(args.points, args.planes)
    settings = FitSettings(steps_per_stage=args.steps, **({"resolution": args.resolution} if args.resolution else {}))
    result = fit_cloud(cloud, None, settings, long_axis=long_axis, source=str(args.points))
    write_reconstruction(result, args.out, args.format)
    _print_meshes(result.meshes, args.out, args.format)


@command("metrics")
def _metrics(args: argparse.Namespace) -> None:
    from ndm.io.mesh import load_mesh

    pred, gt = load_mesh(args.pred), load_mesh(args.gt)
    from ndm.evaluate.metrics import mesh_metrics

    result = mesh_metrics(pred, gt, n_points=args.points, seed=args.seed)
    print(json.dumps({k: float(v) for k, v in result.items()}))


# ------------------------------------------------------------------------------------------------- parser

LABELS_HELP = ("label numbers: a preset (ukbb, mnms: 1/2/3; acdc: 3/2/1; mmwhs: 500/205/600; ndm: 1/2/4 for LV "
               "blood pool/LV myocardium/RV blood pool) or e.g. lv_blood_pool=1,lv_myocardium=2,rv_blood_pool=4")


def _add_preparation(sub: argparse._SubParsersAction) -> None:
    """The arguments of synth, mesh, slice, normalise, import-gp and import-stack."""
    p = sub.add_parser("synth", help="generate a synthetic HR cohort (NIfTI masks, sheet, truth JSON)")
    p.add_argument("--n", type=_positive, required=True, help="number of subjects (>= 1)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--population", default="normal", help="population preset (normal, dilated)")
    p.add_argument("--out", type=_output_folder, required=True, help="output folder")

    p = sub.add_parser("mesh", help="ground-truth meshes lv_endo/lv_epi/rv.vtp from a label map")
    p.add_argument("mask", type=_input_file, help="label map (.nii or .nii.gz)")
    p.add_argument("--labels", type=_labels, required=True, help=LABELS_HELP)
    p.add_argument("--out", type=_output_folder, required=True, help="output folder")

    p = sub.add_parser("slice", help="slice a label map at 10 SAX + 3 LAX planes into a sparse labelled cloud")
    p.add_argument("mask", type=_input_file, help="label map (.nii or .nii.gz)")
    p.add_argument("--labels", type=_labels, required=True, help=LABELS_HELP)
    p.add_argument("--out", type=_output_file, required=True, help="output CSV (x,y,z,surface,view,plane)")
    p.add_argument("--planes", type=_output_file, help="output JSON of the planes (default: OUT with .planes.json)")
    p.add_argument("--points", type=_integer(SLICE_MIN_POINTS, why=f" (one point per surface on each of the "
                                                                   f"{SLICE_PLANES} planes)"),
                   default=1200, help=f"total points after farthest point sampling (>= {SLICE_MIN_POINTS})")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--misalignment-mm", type=_number(0.0, inclusive=True), default=0.0,
                   help="random in-plane shift per plane (>= 0)")

    p = sub.add_parser("normalise", help="normalise a sparse cloud into the model frame")
    p.add_argument("points", type=_input_file, help="sparse cloud CSV")
    p.add_argument("--out", type=_output_file, required=True, help="output .npz")
    p.add_argument("--frame", type=_output_file, help="output frame JSON (default: OUT with .json)")
    p.add_argument("--gt", type=_input_folder, help="folder of ground-truth meshes to normalise with the same frame")

    p = sub.add_parser("import-gp", help="convert a biv-me guide-point file to the sparse-cloud CSV")
    p.add_argument("gpfile", type=_input_file, help="GPFile_NNN.txt")
    p.add_argument("--slices", type=_input_file,
                   help="SliceInfoFile.txt (slice orientations; the SAX normal is the long axis)")
    p.add_argument("--out", type=_output_file, required=True, help="output CSV (x,y,z,surface,view,plane; world mm)")
    p.add_argument("--planes", type=_output_file, help="output planes JSON (default: OUT with .planes.json)")
    p.add_argument("--landmarks", type=_output_file, help="output CSV of apex, valve, insert and RV epicardial "
                                                          "points (default: OUT with .landmarks.csv)")

    p = sub.add_parser("import-stack", help="contours of a SAX segmentation stack (+ LAX slices) as scanned -> "
                                            "the sparse-cloud CSV, planes JSON and Simpson's volumes")
    p.add_argument("sax", type=_input_file, help="SAX stack label map (.nii/.nii.gz, slices along the 3rd axis)")
    p.add_argument("--lax", type=_input_file, nargs="+", default=[], metavar="FILE",
                   help="LAX segmentation slices of the same scan (e.g. seg4_la_4ch_ED.nii.gz)")
    p.add_argument("--labels", type=_labels, required=True, help=LABELS_HELP)
    p.add_argument("--lax-labels", type=_labels, help="label numbers of the LAX files (default: --labels)")
    p.add_argument("--out", type=_output_file, required=True, help="output CSV (x,y,z,surface,view,plane; world mm)")
    p.add_argument("--planes", type=_output_file, help="output planes JSON with the stack's provenance and "
                                                       "Simpson's volumes (default: OUT with .planes.json)")


def _add_model(sub: argparse._SubParsersAction) -> None:
    """The arguments of reconstruct and metrics."""
    p = sub.add_parser("reconstruct", help="reconstruct the three surfaces from a sparse cloud with a trained model")
    p.add_argument("points", type=_input_file, help="sparse cloud CSV in world mm (any size, any scanner orientation)")
    p.add_argument("--model", type=_input_file,
                   help="model.pt written by the workflow (default: the shipped models/ndm_pretrained.pt)")
    p.add_argument("--out", type=_output_folder, required=True, help="output folder")
    p.add_argument("--resolution", type=_resolution, help="u-rows x v-columns of every surface, e.g. 100x200")
    p.add_argument("--planes", type=_planes_file,
                   help="planes JSON of the cloud (its SAX normal then gives the long axis)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--refine", action="store_true",
                     help="test-time refinement as the workflow's ndm_refined: the shape code and heads, then a "
                          "per-subject diffeomorphic kernel flow (about 5 s on 2 CPU threads)")
    how.add_argument("--refine-steps", type=_integer(0), default=0,
                     help="only the first phase of the refinement, this many steps on the input cloud (>= 0; "
                          "default 0: the forward pass only; 100 takes about 6 s)")
    how.add_argument("--passes", type=_integer(1), default=1,
                     help="the mean of this many forward passes, each on another draw of the encoder's input points "
                          "(>= 1; default 1; 8 passes cost about 6 x one and gain about 0.1 mm on clinical stacks)")
    p.add_argument("--refine-lr", type=_number(0.0, inclusive=False), default=0.05,
                   help="Adam learning rate of the refinement (> 0)")
    p.add_argument("--align", type=_alignment, default="affine", metavar="none|rigid|similarity|affine",
                   help="the one global map (shared by the three surfaces) the forward pass is finally aligned to the "
                        "input points by (default affine; --refine fits the pose itself and is not aligned)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--format", type=_mesh_format, default=DEFAULT_MESH_FORMAT, metavar="|".join(MESH_FORMATS),
                   help="mesh format: the .vtp files are always written; another format writes the same meshes "
                        "beside them, same names (default vtp)")

    p = sub.add_parser("fit", help="fit the deformable model to a sparse cloud, no trained model needed (the fit "
                                   "baseline: a few seconds)")
    p.add_argument("points", type=_input_file, help="sparse cloud CSV in world mm (any size, any scanner orientation)")
    p.add_argument("--out", type=_output_folder, required=True, help="output folder (the files of ndm reconstruct)")
    p.add_argument("--planes", type=_planes_file,
                   help="planes JSON of the cloud (its SAX normal then gives the long axis)")
    p.add_argument("--steps", type=_positive, default=40, help="Adam steps per MSL stage (>= 1)")
    p.add_argument("--resolution", type=_resolution, help="u-rows x v-columns while fitting and of the output")
    p.add_argument("--format", type=_mesh_format, default=DEFAULT_MESH_FORMAT, metavar="|".join(MESH_FORMATS),
                   help="mesh format: the .vtp files are always written; another format writes the same meshes "
                        "beside them, same names (default vtp)")

    p = sub.add_parser("metrics", help="CD, EMD, P2F, NC, ENF, SI, HD95 of a predicted mesh against a ground truth")
    p.add_argument("pred", type=_input_file, help="predicted mesh (mm)")
    p.add_argument("gt", type=_input_file, help="ground-truth mesh (mm)")
    p.add_argument("--points", type=_positive, default=3000, help="area-uniform samples per mesh (>= 1)")
    p.add_argument("--seed", type=_seed, default=0)


def build_parser() -> Parser:
    """The ``ndm`` parser with every sub-command."""
    parser = Parser(prog="ndm", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command")
    _add_preparation(sub)
    _add_model(sub)
    return parser


# --------------------------------------------------------------------------------------------------- main

def _same_family(hit: Path, path: Path) -> bool:
    """Whether ``hit`` sits beside ``path`` and shares its first name part: a default output derived from it
    (``p.csv`` -> ``p.planes.json``) or an atomic write's temporary (``.p.csv.x1y2.tmp.csv``)."""
    return hit.parent == path.parent and hit.name.lstrip(".").startswith(path.name.split(".")[0] + ".")


def _user_path(err: OSError, args: argparse.Namespace) -> Path | None:
    """The path the user gave that ``err`` is about, or None when it is about none of them. Tried in order: the
    path itself, a file inside it (a folder), a file derived from it beside it, a folder above it."""
    given = [Path(os.path.abspath(v)) for v in vars(args).values() if isinstance(v, Path)]
    names = [n for n in (err.filename2, err.filename) if isinstance(n, (str, bytes, os.PathLike))]
    hits = [Path(os.path.abspath(os.fsdecode(n))) for n in names]
    relations: tuple[Callable[[Path, Path], bool], ...] = (
        lambda hit, path: hit == path, lambda hit, path: path in hit.parents, _same_family,
        lambda hit, path: hit in path.parents)
    return next((path for related in relations for hit in hits for path in given if related(hit, path)), None)


def _fail(args: argparse.Namespace, message: str) -> int:
    """Print the one error line of the command and return its exit status, 2."""
    print(f"ndm {args.command}: error: {message}", file=sys.stderr)
    return 2


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """``warnings.showwarning`` for the command line: one ``WARNING`` line, without the source location."""
    print(f"WARNING {category.__name__}: {str(message).splitlines()[0] if str(message) else ''}",
          file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Run ``ndm`` with ``argv`` (default: the process arguments); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.error(f"no command given; choose one of {', '.join(COMMANDS)} (ndm COMMAND --help for its arguments)")
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    warnings.showwarning = _one_line_warning
    try:
        COMMANDS[args.command](args)
    except InputError as err:
        return _fail(args, str(err))
    except BrokenPipeError:  # the reader of stdout left (ndm ... | head): stop quietly, as cat does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as err:
        path = _user_path(err, args)
        if path is None:
            raise
        name = err.filename2 or err.filename  # os.replace(tmp, target) names the target second
        detail = "" if name in (None, str(path)) else f" ({name})"
        return _fail(args, InputError(path, f"{err.strerror or type(err).__name__}{detail}",
                                      "check the path and its permissions").one_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
