"""Ship a trained NDM as the pretrained model: copy it to models/ndm_pretrained.pt and measure the card's figures.

    python scripts/ship_model.py results_full/models/ndm/model.pt
    python scripts/ship_model.py models/ndm_pretrained.pt   # the card's table again (after a change of inference)

Writes models/ndm_pretrained.pt and models/ndm_pretrained_test_cd.csv (the forward pass's CD on the default
cohort's test split, per subject, phase and surface; tests/test_pretrained.py recomputes it) and prints the
per-phase means for models/README.md.
"""
import argparse
import shutil
import tempfile
from pathlib import Path

import yaml

from ndm.pretrained import CARD_TABLE, SHIPPED_MODEL, synthetic_test_cd

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("model", type=Path, help="model.pt of the full training (config/full.yaml)")
args = parser.parse_args()
SHIPPED_MODEL.parent.mkdir(exist_ok=True)
if args.model.resolve() != SHIPPED_MODEL.resolve():
    shutil.copyfile(args.model, SHIPPED_MODEL)
config = yaml.safe_load((Path(__file__).resolve().parents[1] / "config.yaml").read_text())
with tempfile.TemporaryDirectory() as workdir:
    table = synthetic_test_cd(SHIPPED_MODEL, workdir, config)
table.to_csv(CARD_TABLE, index=False, float_format="%.6f")
print(table.groupby(["phase", "surface"])["cd_mm"].mean().unstack().round(3))
print(table.groupby("phase")["cd_mm"].mean().round(3))
