"""The docs site (mkdocs.yml: docs/ plus the API reference from the docstrings) builds
with --strict, and --strict does fail on a broken link or anchor."""

import os
import re
import shutil
import subprocess
import sys

import pytest

yaml = pytest.importorskip("yaml")
pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _build(config, site):
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _config(tmp_path, docs_dir):
    with open(os.path.join(ROOT, "mkdocs.yml")) as f:
        cfg = yaml.safe_load(f)
    cfg["docs_dir"] = str(docs_dir)
    cfg["plugins"][1]["mkdocstrings"]["handlers"]["python"]["paths"] = [ROOT]
    cfg["hooks"] = [os.path.join(ROOT, h) for h in cfg.get("hooks", [])]
    options = cfg["plugins"][1]["mkdocstrings"]["handlers"]["python"]["options"]
    options["extensions"] = [os.path.join(ROOT, e) for e in options.get("extensions", [])]
    path = tmp_path / "mkdocs.yml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_docs_build_strict_with_the_api_reference(tmp_path):
    out = _build(os.path.join(ROOT, "mkdocs.yml"), tmp_path / "site")
    assert out.returncode == 0, out.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    for name in ("DDMRFaultEnv", "DDMRFaultVectorEnv", "DDMRVecEnv", "load_policy", "evaluate"):
        assert name in api, name
    assert "Fault-tolerant trajectory tracking of a differential-drive mobile robot" in api  # a docstring
    pages = ("model", "env", "results", "leaderboard", "headroom", "paper", "reliability", "speed", "layout")
    for page in pages + ("changelog",):
        assert (tmp_path / "site" / page / "index.html").exists(), page
    # defaults shown as values, cross-references resolved, no raw reST roles
    assert "CORE_DEFAULTS" not in api
    signature = re.sub(r"<[^>]+>", "", api)
    # the env's **overrides shown as EnvConfig's fields, the core's defaults as values
    assert (
        "DDMRFaultEnv(*, scenario='random', render_mode=None, config=None, core_config=None, action_mode='gains', inner_controller='asmc'"
        in signature
    )
    assert "EnvConfig(action_mode='gains'" in signature and "k0=(2.0, 150.0, 5.0)" in signature
    assert "episode_seconds=20.0" in signature
    assert "/work/" not in signature and "/home/" not in signature  # no path of the build machine
    for role in (":func:", ":class:", ":meth:", ":data:", ":mod:"):
        assert role not in api, role
    assert 'href="#ddmr_env.stats.mean_ci"' in api  # a cross-reference in ddmr_env.stats's docstring
    # the home page is the README: its install lines and its quickstart
    home = (tmp_path / "site" / "index.html").read_text()
    text = re.sub(r"<[^>]+>", "", home)
    assert 'pip install "ddmr-env[sb3]"' in text and "DDMRVecEnv(8)" in text
    assert 'href="changelog/"' in home  # README's link to CHANGELOG.md, to the site's page
    changes = (tmp_path / "site" / "changelog" / "index.html").read_text()
    assert "Unreleased" in changes and 'href="../env/#planners"' in changes  # docs/ links rewritten
    # equations are MathML, typeset at build time
    model = (tmp_path / "site" / "model" / "index.html").read_text()
    assert "<math" in model and "arithmatex" not in model


@pytest.mark.parametrize("broken", ["[gone](nowhere.md)", "[gone](#no-such-section)"])
def test_strict_build_fails_on_a_broken_link(tmp_path, broken):
    docs = tmp_path / "docs"
    shutil.copytree(os.path.join(ROOT, "docs"), docs)
    with open(docs / "env.md", "a") as f:
        f.write(f"\nSee {broken}.\n")
    out = _build(_config(tmp_path, docs), tmp_path / "site")
    assert out.returncode != 0
    assert broken.split("(")[1].rstrip(")") in out.stderr
