"""The README's examples work as printed: the two commands, a controller, the Python API
and the Gymnasium environment."""

import json
import re
from pathlib import Path

from turtlescout.cli import main

README = Path(__file__).parents[1] / "README.md"


def test_readme_opens_with_the_two_commands():
    text = README.read_text()
    first_block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert first_block == [
        "python3 -m pip install -e . && turtlescout run",
        "python3 -m pip install -e '.[test]' && python3 -m pytest",
    ]


def test_readme_controller_example_runs(tmp_path, monkeypatch):
    code = re.search(r"```python\n# my_bot.py\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(code.strip().splitlines()) <= 20
    (tmp_path / "my_bot.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "run"
    assert main(["run", "--controller", "my_bot:Bouncer", "--time-limit", "30",
                 "--arena-seed", "4", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    assert metrics["path_length_m"] > 1.0


def _python_block(heading: str) -> str:
    """The first ```python block under the README section ``heading``."""
    text = README.read_text()
    section = text[text.index(f"\n## {heading}"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_python_api_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(_python_block("From Python"), "README.md", "exec"), {"__name__": "readme"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("completed ")
    assert [line.split()[:2] for line in lines[1:]] == [["0", "completed"], ["1", "completed"]]
    for seed in (0, 1):
        metrics = json.loads((tmp_path / f"runs/sweep/{seed}/metrics.json").read_text())
        assert metrics["status"] == "completed" and metrics["controller"] == "frontier"
        assert (tmp_path / f"runs/sweep/{seed}/report.html").is_file()


def test_readme_gymnasium_example_runs():
    namespace = {"__name__": "readme"}
    exec(compile(_python_block("Reinforcement learning"), "README.md", "exec"), namespace)
    assert namespace["truncated"] is True and namespace["obs"]["scan"].shape == (640,)
    assert namespace["total"] > 0.0
    assert namespace["info"]["metrics"]["sim_time_s"] == 30.0
