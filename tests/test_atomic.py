"""Atomic writes: the finished file has the mode the umask gives (shared results), and failures leave nothing."""

from __future__ import annotations

import os
import stat

import pandas as pd
import pytest

from ndm.io.atomic import atomic_path, write_csv, write_json, write_text


@pytest.fixture
def umask():
    """Set the process umask for one test and restore it afterwards."""
    saved = os.umask(0o022)
    os.umask(saved)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(saved)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664), (0o077, 0o600)])
def test_written_file_has_the_mode_the_umask_gives(umask, tmp_path, mask, expected):
    umask(mask)
    write_text(tmp_path / "table.csv", "a,b\n")
    write_json(tmp_path / "frame.json", {"scale": 1.0})
    for name in ("table.csv", "frame.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == expected


def test_mode_matches_a_plain_open(umask, tmp_path):
    umask(0o022)
    (tmp_path / "plain.txt").write_text("x")
    write_text(tmp_path / "atomic.txt", "x")
    assert (tmp_path / "atomic.txt").stat().st_mode == (tmp_path / "plain.txt").stat().st_mode


def test_failed_write_leaves_no_file(tmp_path):
    target = tmp_path / "out" / "mesh.vtp"
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert not target.exists()
    assert list(target.parent.iterdir()) == []


def test_write_csv_makes_the_folder_and_writes_the_table_only(tmp_path):
    target = tmp_path / "bench" / "table.csv"
    write_csv(target, pd.DataFrame({"case": ["a", "b"], "cd_mm": [1.23456, 2.0]}), "%.2f")
    assert target.read_text() == "case,cd_mm\na,1.23\nb,2.00\n"
    assert [p.name for p in target.parent.iterdir()] == ["table.csv"]
