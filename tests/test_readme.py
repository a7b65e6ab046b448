"""The README's Python example runs as written; its two commands are the documented ones."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_python_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (example,) = _blocks("python")
    exec(compile(example, "README.md", "exec"), {})
    assert (tmp_path / "results" / "example" / "summary.json").is_file()
    assert (tmp_path / "figures" / "paths.png").is_file()


def test_toml_example_is_a_valid_scenario(tmp_path):
    from formation_dfd.scenarios import load_scenario

    (toml,) = _blocks("toml")
    path = tmp_path / "example.toml"
    path.write_text(toml)
    sc = load_scenario(path)
    assert sc.formation_graph().predecessors[4] == (3, 4)


def test_two_commands():
    install, tests = _blocks("sh")[:2]
    assert "pip install -e '.[test]'" in install and "formation-dfd run paper" in install
    assert tests.strip() == "python -m pytest"
    ci = (README.parent / ".ci" / "run").read_text()
    assert "\npython -m pytest\n" in ci
