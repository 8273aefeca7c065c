"""The README's controller example works as printed."""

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
