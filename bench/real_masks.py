"""CD of a trained model on the shipped real HR label maps (ghdheart ED/ES, mmwhs-ct1002), against the template.

    python bench/real_masks.py MODEL.pt --template results/models/template/template.npz
                               [--out results/bench/real_masks.csv]

Each label map is prepared as the workflow prepares a mask cohort (config.yaml's slicing, i.e. the paper protocol
of 10 SAX and 3 LAX planes, and normalisation; ``ndm.evaluate.mask_cases``), then reconstructed by the model's
forward pass (``ndm``), by its refinement as ``ndm_refined`` of config.yaml (``ndm_refined``) and by the template
baseline of a default run (``template``), and measured by the evaluation's 3,000-point CD against the label
map's own ground-truth meshes. Prints the surface-mean CD per case and method and each method's largest self-intersection
(``si``); writes only ``--out``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd
import yaml

from ndm.anatomy import LABEL_PRESETS, LabelMap
from ndm.evaluate.mask_cases import mask_case_cd
from ndm.io.atomic import write_csv
from ndm.methods import model_runner, template_runner
from ndm.refine import RefineSettings

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
#: ghdheart's label numbers, as config/real.yaml reads them.
GHDHEART_LABELS = {"lv_blood_pool": 1, "lv_myocardium": 2, "rv_blood_pool": 4}
#: (subject, phase, label map, its label numbers): MM-WHS by its preset.
CASES = [("ghd01", "ED", REAL / "ghdheart" / "label_ED.nii.gz", GHDHEART_LABELS),
         ("ghd01", "ES", REAL / "ghdheart" / "label_ES.nii.gz", GHDHEART_LABELS),
         ("ct1002", "ED", REAL / "mmwhs-ct1002" / "ct_train_1002_label.nii.gz", LABEL_PRESETS["mmwhs"])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--template", required=True, help="template.npz of a default run")
    parser.add_argument("--out", default="results/bench/real_masks.csv")
    args = parser.parse_args()
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    refined = dict(config["reconstruct"]["refined"]["ndm_refined"])
    refined.pop("model")
    extent = config["normalisation"]["extent"]
    runners = {"ndm": model_runner(args.model, seed=config["seed"]),
               "ndm_refined": model_runner(args.model, RefineSettings.from_dict(refined), seed=config["seed"]),
               "template": template_runner(args.template, extent)}
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for subject, phase, mask, labels in CASES:
            rows += mask_case_cd(mask, LabelMap.from_mapping(dict(labels)), runners, Path(workdir) / subject / phase,
                                 config["slicing"], config["normalisation"], config["seed"], (subject, phase),
                                 config["evaluate"]["n_points"], config["evaluate"]["seed"])
    table = pd.DataFrame(rows)
    print(table.pivot_table(index=["subject", "phase"], columns="method", values="cd_mm", aggfunc="mean").round(2))
    print("largest SI per method:", table.groupby("method")["si"].max().to_dict())
    write_csv(args.out, table, "%.4f")


if __name__ == "__main__":
    main()
