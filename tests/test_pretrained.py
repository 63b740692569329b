"""The shipped pretrained model (models/ndm_pretrained.pt): found by `ndm reconstruct` without --model, its card's
synthetic figures reproduced, and a clear line where an installation has none."""

from __future__ import annotations

import pandas as pd
import pytest
import yaml

import ndm.pretrained as pretrained
from analytic import analytic_heart
from conftest import REPO
from ndm.errors import InputError
from ndm.io.nifti import save_label_map
from ndm.prepare.slicing import slice_subject


def test_a_missing_shipped_model_is_one_line_naming_the_fix(tmp_path, monkeypatch):
    monkeypatch.setattr(pretrained, "SHIPPED_MODEL", tmp_path / "models" / "ndm_pretrained.pt")
    with pytest.raises(InputError) as err:
        pretrained.shipped_model()
    message = str(err.value)
    assert "ndm_pretrained.pt" in message and "--model" in message and "\n" not in message


@pytest.mark.parametrize("how", [[], ["--passes", "3"]], ids=["one pass", "three passes"])
def test_reconstruct_without_a_model_uses_the_shipped_one(tmp_path, ndm_cli, how):
    heart = analytic_heart()
    mask = tmp_path / "heart.nii.gz"
    save_label_map(mask, heart.volume.data, heart.volume.affine)
    slice_subject(mask, heart.labels, tmp_path / "p.csv", tmp_path / "p.planes.json", n_points=1200, seed=0)
    proc = ndm_cli("reconstruct", str(tmp_path / "p.csv"), "--planes", str(tmp_path / "p.planes.json"),
                   "--out", str(tmp_path / "rec"), *how)
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in (tmp_path / "rec").iterdir()} >= {"lv_endo.vtp", "lv_epi.vtp", "rv.vtp", "params.csv",
                                                             "frame.json"}


def test_passes_and_refinement_are_one_or_the_other(tmp_path, ndm_cli):
    (tmp_path / "p.csv").write_text("x,y,z,surface,view,plane\n")
    proc = ndm_cli("reconstruct", str(tmp_path / "p.csv"), "--out", str(tmp_path / "rec"), "--passes", "2", "--refine")
    assert proc.returncode == 2 and "not allowed with argument" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_the_shipped_model_reproduces_its_cards_synthetic_figures(tmp_path):
    """The default cohort's test split regenerated and reconstructed: every CD within 0.05 mm of the card's table."""
    card = pd.read_csv(pretrained.CARD_TABLE)
    config = yaml.safe_load((REPO / "config.yaml").read_text())
    measured = pretrained.synthetic_test_cd(pretrained.shipped_model(), tmp_path, config)
    merged = card.merge(measured, on=["subject", "phase", "surface"], suffixes=("_card", "_now"))
    assert len(merged) == len(card) == len(measured) > 0
    assert (merged["cd_mm_card"] - merged["cd_mm_now"]).abs().max() < 0.05
    means = merged.groupby("phase")[["cd_mm_card", "cd_mm_now"]].mean()
    assert (means["cd_mm_card"] - means["cd_mm_now"]).abs().max() < 0.05
