"""Logging for workflow jobs and the command line: one format, a file per Snakemake job."""

from __future__ import annotations

import contextlib
import logging
from pathlib import Path
from typing import Iterator

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


@contextlib.contextmanager
def job_log(path: str | Path) -> Iterator[logging.Logger]:
    """Send logging, warnings, stdout and stderr of one job to ``path`` (line-buffered, so progress shows live)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", buffering=1) as stream:
        handler = logging.StreamHandler(stream)
        handler.setFormatter(logging.Formatter(FORMAT))
        root = logging.getLogger()
        root.addHandler(handler)
        root.setLevel(logging.INFO)
        logging.captureWarnings(True)
        logger = logging.getLogger("ndm.job")
        try:
            with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream):
                yield logger
        except Exception as err:
            logger.error("%s", err)
            raise
        finally:
            root.removeHandler(handler)
