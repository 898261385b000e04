"""Every Python snippet of README.md runs on its own, in a fresh namespace."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SNIPPETS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def test_the_readme_has_snippets():
    assert len(SNIPPETS) >= 2


@pytest.mark.parametrize("number", range(len(SNIPPETS)))
def test_readme_snippet_runs_alone(number, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the snippets name fixtures/ relative to a clone's root
    exec(compile(SNIPPETS[number], f"README.md snippet {number}", "exec"), {})
