"""The finished model: ``model.pt``, the per-epoch training log of every stage, and a loss-curve figure."""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from ndm.io.atomic import atomic_path  # noqa: E402


def plot_loss_curve(log: pd.DataFrame, out_png: str | Path, title: str = "") -> None:
    """Training loss and validation Chamfer (mm) against the global epoch, stages shaded alternately."""
    log = log.reset_index(drop=True)
    x = range(1, len(log) + 1)
    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(11, 4))
    ax_loss.plot(x, log["loss"], marker=".", color="black", label="total loss")
    if "val_cd_mm" in log:
        ax_val.plot(x, log["val_cd_mm"], marker=".", color="#d62728", label="validation CD (mean)")
        for column, colour in (("val_cd_lv_endo_mm", "#ff9896"), ("val_cd_lv_epi_mm", "#1f77b4"),
                               ("val_cd_rv_mm", "#2ca02c")):
            if column in log:
                ax_val.plot(x, log[column], lw=1, color=colour, label=column[7:-3])
    start = 0
    for index, (stage, group) in enumerate(log.groupby("stage", sort=False)):
        for ax in (ax_loss, ax_val):
            if index % 2:
                ax.axvspan(start + 0.5, start + len(group) + 0.5, color="0.92", lw=0)
        ax_loss.text(start + 1, ax_loss.get_ylim()[1], stage, fontsize=7, va="top", rotation=90)
        start += len(group)
    ax_loss.set(xlabel="epoch (all stages)", ylabel="training loss (normalised units)", yscale="log")
    ax_val.set(xlabel="epoch (all stages)", ylabel="Chamfer distance (mm)")
    ax_val.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out_png) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def finalise_model(last_checkpoint: str | Path, stage_logs: list[str], out_model: str | Path,
                   out_log: str | Path, out_png: str | Path, model_name: str = "ndm") -> pd.DataFrame:
    """Copy the last stage's checkpoint to ``out_model``; concatenate the stage logs; draw the curve."""
    log = pd.concat([pd.read_csv(p) for p in stage_logs], ignore_index=True)
    log.insert(0, "model", model_name)
    with atomic_path(out_model) as tmp:
        shutil.copyfile(last_checkpoint, tmp)
    with atomic_path(out_log) as tmp:
        log.to_csv(tmp, index=False)
    plot_loss_curve(log, out_png, title=f"model {model_name}")
    return log
