"""Results folders: whole or not at all, and never over files this package did not write."""

from __future__ import annotations

import os

import pytest

from formation_dfd.cli import main
from formation_dfd.results.folder import (
    MARKER_NAME,
    OutputFolderError,
    check_replaceable,
    staged_folder,
)

MARKER = "summary.json"


def earlier_output(out, what="test"):
    """A folder as an earlier ``what`` left it: its files and the marker."""
    with staged_folder(out, MARKER, what) as tmp:
        (tmp / MARKER).write_text("old")
        (tmp / "stale.png").write_text("old figure")


def test_new_folder_is_written_whole(tmp_path):
    out = tmp_path / "a" / "b"
    with staged_folder(out, MARKER, "test") as tmp:
        (tmp / MARKER).write_text("{}")
        assert not out.exists()  # nothing visible until the whole folder is ready
    assert (out / MARKER).read_text() == "{}"
    assert sorted(p.name for p in out.parent.iterdir()) == ["b"]  # no staging left behind


def test_earlier_output_is_replaced_and_empty_folder_accepted(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    check_replaceable(out, MARKER, "test")  # empty: fine
    out.rmdir()
    earlier_output(out)
    with staged_folder(out, MARKER, "test") as tmp:
        (tmp / MARKER).write_text("new")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, MARKER_NAME])
    assert (out / MARKER).read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_file_of_the_right_name_or_another_commands_output_is_not_enough(tmp_path):
    # A project folder that happens to hold a summary.json is not ours to delete, nor is
    # another command's output.
    project = tmp_path / "project"
    project.mkdir()
    (project / MARKER).write_text("{}")
    (project / "thesis.tex").write_text("precious")
    with pytest.raises(OutputFolderError, match="not an earlier test output"):
        check_replaceable(project, MARKER, "test")
    other = tmp_path / "other"
    earlier_output(other, what="formation-dfd first-order")
    with pytest.raises(OutputFolderError):
        check_replaceable(other, MARKER, "test")


def test_the_working_folder_is_not_replaced(tmp_path, monkeypatch):
    out = tmp_path / "run"
    earlier_output(out)
    (out / "inner").mkdir()
    for cwd in (out, out / "inner"):
        monkeypatch.chdir(cwd)
        with pytest.raises(OutputFolderError, match="working in"):
            check_replaceable(out, MARKER, "test")


def test_a_failure_leaves_the_earlier_folder_untouched(tmp_path):
    out = tmp_path / "run"
    earlier_output(out)
    with pytest.raises(RuntimeError), staged_folder(out, MARKER, "test") as tmp:
        (tmp / MARKER).write_text("half")
        raise RuntimeError("interrupted")
    assert (out / MARKER).read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_foreign_folder_and_file_are_refused_and_kept(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "thesis.tex").write_text("precious")
    with pytest.raises(OutputFolderError, match="not an earlier test output"):
        check_replaceable(data, MARKER, "test")
    afile = tmp_path / "afile"
    afile.write_text("precious")
    with pytest.raises(OutputFolderError, match="is a file"):
        with staged_folder(afile, MARKER, "test"):
            pass
    assert (data / "thesis.tex").read_text() == "precious"
    assert afile.read_text() == "precious"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_parent_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputFolderError, match="not a writable folder"):
            check_replaceable(locked / "out", MARKER, "test")
    finally:
        locked.chmod(0o700)


def test_run_refuses_a_foreign_out_before_simulating(tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    (data / "keep.txt").write_text("keep")
    status = main(["run", "paper", "--duration", "20", "--no-fault", "--out", str(data)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and "--out" in err[0] and "summary.json" in err[0]
    assert (data / "keep.txt").read_text() == "keep"
    # An earlier run's folder is replaced.
    out = tmp_path / "run"
    assert (
        main(["run", "paper", "--duration", "20", "--no-fault", "--no-figures", "--out", str(out)])
        == 0
    )
    assert (
        main(["run", "paper", "--duration", "20", "--no-fault", "--no-figures", "--out", str(out)])
        == 0
    )
    names = sorted(p.name for p in out.iterdir())
    assert names == [MARKER_NAME, "scenario.json", "summary.json", "traces.nc"]
