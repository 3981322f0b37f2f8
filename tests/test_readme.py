"""The README as a user meets it: its quickstart runs as written, it stays short, its
install lines name real extras, and README and docs carry no stale version labels,
issue numbers or paths on a developer's machine. The recipes' extraction
(tests/recipes.py, which `make recipes` runs in bare venvs) is checked here too."""

from __future__ import annotations

import glob
import os
import re
import subprocess
import sys

import pytest

import ddmr_env
import recipes
from conftest import ROOT

README = os.path.join(ROOT, "README.md")
PAGES = [README, os.path.join(ROOT, "CHANGELOG.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


@pytest.mark.slow  # trains PPO for 4096 steps: about 22 s
def test_the_quickstart_runs_as_written(tmp_path):
    blocks = [t for lang, t, _ in recipes.extract(["README.md"])["quickstart"].blocks if lang == "python"]
    assert len(blocks) == 1
    path = tmp_path / "quickstart.py"
    path.write_text(blocks[0])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run(
        [sys.executable, str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=900, env=env
    )
    assert out.returncode == 0, out.stderr[-3000:]
    # the two prints of the evaluation: the aggregate score and the paired difference
    assert "'mean':" in out.stdout and "'n': 20" in out.stdout, out.stdout[-2000:]


def test_readme_is_short_and_starts_with_install_and_the_two_commands():
    text = read(README)
    assert len(text.splitlines()) <= 250
    heads = re.findall(r"^## (.+)$", text, re.M)
    assert heads[:3] == ["Install", "The two commands", "Quickstart"], heads
    assert "make demo" in text and "make test" in text
    for page in re.findall(r"\]\(docs/([a-z]+\.md)", text):
        assert os.path.exists(os.path.join(ROOT, "docs", page)), page


def test_readme_install_lines_name_real_extras():
    tomllib = pytest.importorskip("tomllib")
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        project = tomllib.load(f)["project"]
    extras = set(project["optional-dependencies"])
    named = set(re.findall(r'pip install "(?:ddmr-env|\.)\[([a-z0-9]+)\]"', read(README)))
    assert named == extras - {"test", "demo"}, named ^ (extras - {"test", "demo"})
    for page in PAGES:
        for extra in re.findall(r'pip install "(?:ddmr-env|\.)\[([a-z0-9,]+)\]"', read(page)):
            assert set(extra.split(",")) <= extras, (page, extra)


def test_one_version_everywhere():
    tomllib = pytest.importorskip("tomllib")
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        project = tomllib.load(f)["project"]
    with open(os.path.join(ROOT, "Cargo.toml"), "rb") as f:
        cargo = tomllib.load(f)["package"]
    assert "version" not in project and "version" in project["dynamic"]  # maturin takes Cargo.toml's
    assert ddmr_env.__version__ == cargo["version"]
    for url in project.get("urls", {}).values():  # a real address or none
        assert "example" not in url and "ddmr-env/ddmr-env" not in url, url


@pytest.mark.parametrize("page", PAGES, ids=[os.path.relpath(p, ROOT) for p in PAGES])
def test_no_stale_labels_issue_numbers_or_local_paths(page):
    text = read(page)
    assert not re.search(r"\bv\d+\.\d+\b", text), re.search(r".{40}\bv\d+\.\d+\b.{20}", text)
    assert not re.search(r"\bissues? \d+", text, re.I), re.search(r".{40}\bissues? \d+.{20}", text, re.I)
    assert not re.search(r"(/work/|/home/|/Users/|C:\\)", text), page


def test_recipes_are_extracted_with_their_install_lines():
    found = recipes.extract()
    recipes.check(found)  # each recipe has its budgets, and every budget still matches its docs
    assert {name: r.extra for name, r in found.items()} == {
        "quickstart": "sb3",
        "zoo": "zoo",
        "cleanrl": "cleanrl",
        "sweep": "sweep",
        "rllib": "rllib",
    }
    for r in found.values():
        script = "".join(t for _, t, _ in r.blocks)
        assert script.count("pip install") == 1, r.name  # exactly its own install line


def test_a_budget_that_no_longer_matches_its_docs_fails(monkeypatch):
    found = recipes.extract()
    monkeypatch.setitem(recipes.BUDGETS, "cleanrl", [("--total-timesteps 999", "--total-timesteps 1")])
    with pytest.raises(SystemExit, match="no longer matches its docs"):
        recipes.check(found)
