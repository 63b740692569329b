"""Snakemake adapter: the QC pictures of every subject and phase of a cohort, and their montage."""
from pathlib import Path

from ndm.logs import job_log
from ndm.prepare.qc import QCRenderer, montage

with job_log(snakemake.log[0]):
    folder = Path(snakemake.output.pngs)
    folder.mkdir(parents=True, exist_ok=True)
    pngs = []
    with QCRenderer() as renderer:
        for gt, points, planes, title in zip(snakemake.input.gt, snakemake.input.points, snakemake.input.planes,
                                             snakemake.params.titles):
            png = folder / (title.replace(" ", "_") + ".png")
            renderer.render(Path(gt).parent, points, planes, png, title=title)
            pngs.append(str(png))
    montage(pngs, snakemake.output.montage)
