"""The stage cache of ``formation-dfd paper``: reuse, invalidation, and nothing half-written.

Toy stages (a few bytes each) stand in for the real ones, so that every path through
:class:`formation_dfd.report.pipeline.Pipeline` runs in milliseconds; test_paper.py runs the
real chain.
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from formation_dfd.report.pipeline import (
    STAMP_NAME,
    Pipeline,
    PipelineError,
    Stage,
    stage_key,
    staged,
)


class Toy:
    """Three stages a -> b -> c whose inputs and behaviour a test changes between runs."""

    def __init__(self) -> None:
        self.inputs = {"a": 1, "b": 2, "c": 3}
        self.builds: list[str] = []
        self.fail: str | None = None
        self.interrupt: str | None = None

    def stage(self, name: str, reads: tuple[str, ...]) -> Stage:
        def inputs(p: Pipeline) -> dict:
            return {"x": self.inputs[name]}

        def build(p: Pipeline, folder: Path) -> dict:
            self.builds.append(name)
            with staged(folder) as tmp:
                (tmp / "out.txt").write_text(
                    f"{name}={self.inputs[name]}"
                    + "".join(f";{r}:{(p.folder(r) / 'out.txt').read_text()}" for r in reads)
                )
                if name == self.fail:
                    raise RuntimeError(f"{name} broke")
                if name == self.interrupt:
                    raise KeyboardInterrupt
            return {"value": self.inputs[name]}

        return Stage(name, f"toy {name}", reads, inputs, build)

    def pipeline(self, out: Path, force: bool = False, lines: list | None = None) -> Pipeline:
        stages = (self.stage("a", ()), self.stage("b", ("a",)), self.stage("c", ("b",)))
        return Pipeline(out, stages, force=force, progress=None if lines is None else lines.append)


def _statuses(outcomes) -> dict[str, str]:
    return {n: o.status for n, o in outcomes.items()}


def test_a_second_run_reuses_every_stage(tmp_path):
    toy = Toy()
    first = toy.pipeline(tmp_path).run()
    assert _statuses(first) == {"a": "built", "b": "built", "c": "built"}
    lines: list[str] = []
    second = toy.pipeline(tmp_path, lines=lines).run()
    assert _statuses(second) == {"a": "cached", "b": "cached", "c": "cached"}
    assert toy.builds == ["a", "b", "c"]
    assert {n: o.key for n, o in first.items()} == {n: o.key for n, o in second.items()}
    assert all("up to date, reused" in line for line in lines) and len(lines) == 3
    # the record and the wall time of the build come back from the stamp
    assert second["b"].record == {"value": 2}
    assert second["b"].built_in_s == first["b"].built_in_s


def test_a_changed_input_redoes_that_stage_and_those_that_read_it(tmp_path):
    toy = Toy()
    toy.pipeline(tmp_path).run()
    toy.inputs["b"] = 20
    outcomes = toy.pipeline(tmp_path).run()
    assert _statuses(outcomes) == {"a": "cached", "b": "built", "c": "built"}
    assert (tmp_path / "c" / "out.txt").read_text() == "c=3;b:b=20;a:a=1"


def test_force_redoes_every_stage(tmp_path):
    toy = Toy()
    toy.pipeline(tmp_path).run()
    outcomes = toy.pipeline(tmp_path, force=True).run()
    assert set(_statuses(outcomes).values()) == {"built"}


def test_a_failed_stage_is_named_and_the_stages_before_it_are_kept(tmp_path):
    toy = Toy()
    toy.pipeline(tmp_path).run()
    before = (tmp_path / "b" / "out.txt").read_text()
    toy.inputs["b"] = 7
    toy.fail = "b"
    with pytest.raises(PipelineError, match=r"stage b \(toy b\) failed: RuntimeError: b broke"):
        toy.pipeline(tmp_path).run()
    assert PipelineError.exit_status == 1
    # b's folder is the earlier one, whole (its staging folder was removed); c never ran
    assert (tmp_path / "b" / "out.txt").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "c"]
    # the same command resumes: a is reused, b and c rebuilt
    toy.fail = None
    assert _statuses(toy.pipeline(tmp_path).run()) == {"a": "cached", "b": "built", "c": "built"}


def test_an_interrupt_is_not_turned_into_a_stage_failure(tmp_path):
    toy = Toy()
    toy.interrupt = "a"
    with pytest.raises(KeyboardInterrupt):
        toy.pipeline(tmp_path).run()
    assert not (tmp_path / "a").exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no staging folder left behind


def test_a_folder_without_its_stamp_is_redone(tmp_path):
    # the stamp is written after the folder is swapped in: a stop in between leaves no stamp
    toy = Toy()
    toy.pipeline(tmp_path).run()
    (tmp_path / "b" / STAMP_NAME).unlink()
    assert _statuses(toy.pipeline(tmp_path).run()) == {"a": "cached", "b": "built", "c": "cached"}


@pytest.mark.parametrize("damage", ["not json", "[]", '{"format": "other"}'])
def test_a_damaged_stamp_is_redone(tmp_path, damage):
    toy = Toy()
    toy.pipeline(tmp_path).run()
    (tmp_path / "a" / STAMP_NAME).write_text(damage)
    assert _statuses(toy.pipeline(tmp_path).run())["a"] == "built"


def test_the_stamp_says_what_made_the_stage(tmp_path):
    toy = Toy()
    outcomes = toy.pipeline(tmp_path).run()
    stamp = json.loads((tmp_path / "b" / STAMP_NAME).read_text())
    assert stamp["key"] == outcomes["b"].key
    assert stamp["inputs"] == {"x": 2}
    assert stamp["upstream"] == {"a": outcomes["a"].key}
    assert set(stamp["software"]) >= {"formation-dfd", "sources", "numpy", "cvxpy", "control"}
    assert len(stamp["software"]["sources"]) == 64


def test_the_key_depends_on_each_of_its_parts():
    base = stage_key("s", {"x": 1}, {"a": "k"}, {"sources": "h"})
    assert base == stage_key("s", {"x": 1}, {"a": "k"}, {"sources": "h"})
    assert base != stage_key("t", {"x": 1}, {"a": "k"}, {"sources": "h"})
    assert base != stage_key("s", {"x": 2}, {"a": "k"}, {"sources": "h"})
    assert base != stage_key("s", {"x": 1}, {"a": "other"}, {"sources": "h"})
    assert base != stage_key("s", {"x": 1}, {"a": "k"}, {"sources": "edited"})
    # an unlimited sensing range is inf in a scenario: it must hash, not raise
    assert stage_key("s", {"range": float("inf")}, {}, {}) != stage_key("s", {"range": 1}, {}, {})


def test_layout_sources_do_not_enter_the_computing_stages_keys(tmp_path):
    from formation_dfd.report.pipeline import sources_fingerprint

    pkg = tmp_path / "pkg"
    (pkg / "report").mkdir(parents=True)
    (pkg / "data").mkdir()
    (pkg / "kernel.py").write_text("step = 1\n")
    (pkg / "data" / "design.json").write_text("{}\n")
    (pkg / "report" / "html.py").write_text("css = 'a'\n")

    def both() -> tuple[str, str]:
        return sources_fingerprint(report=False, root=pkg), sources_fingerprint(
            report=True, root=pkg
        )

    compute, layout = both()
    (pkg / "report" / "html.py").write_text("css = 'b'\n")  # a layout edit
    assert both() == (compute, both()[1]) and both()[1] != layout
    for edited in (pkg / "kernel.py", pkg / "data" / "design.json"):  # code and data count
        before = both()
        edited.write_text(edited.read_text() + " ")
        after = both()
        assert after[0] != before[0] and after[1] != before[1], edited.name
    # caches and compiled files do not
    before = both()
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "kernel.cpython-311.pyc").write_bytes(b"\0")
    assert both() == before


def test_a_stage_may_only_read_stages_that_run_before_it(tmp_path):
    toy = Toy()
    with pytest.raises(ValueError, match=r"stage 'a' reads \['c'\] before they run"):
        Pipeline(tmp_path, (toy.stage("a", ("c",)), toy.stage("c", ())))


def test_the_paper_command_refuses_a_folder_it_did_not_write(tmp_path, capsys):
    from formation_dfd.cli import main

    theirs = tmp_path / "data"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("years of work")
    assert main(["paper", "--out", str(theirs)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("formation-dfd paper: error: --out: ")
    assert sorted(p.name for p in theirs.iterdir()) == ["thesis.tex"]


def test_the_paper_command_stops_cleanly_on_a_signal(tmp_path, monkeypatch, capsys):
    # SIGINT in the middle of a stage: exit 130, the stage folder as it was (here: none)
    import os

    from formation_dfd.cli import main
    from formation_dfd.report import stages

    def interrupted(p, folder):
        with staged(folder) as tmp:
            (tmp / "part.txt").write_text("half")
            os.kill(os.getpid(), signal.SIGINT)
        return {}

    original = stages.paper_stages

    def patched(rules=False):
        first = original()[0]
        return (Stage(first.name, first.title, (), first.inputs, interrupted),)

    monkeypatch.setattr(stages, "paper_stages", patched)
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [".formation-dfd.json"]
