"""The documentation site (issue 14): strict build, tutorials run, links and images, CLI help lines.

The site is built once per session (`mkdocs build --strict` into a temporary directory): the build
runs every tutorial (tools/docs_hook.py), generates the gallery and the CLI reference, and fails on
any warning. The tests then read the built HTML: every local <a href>, <img src>, <link href> and
<script src> resolves to a file, every image is a PNG or SVG that is not blank, and in headless
Chromium the gallery and a tutorial page show their images loaded.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
HOOK = ROOT / "tools" / "docs_hook.py"
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("[0-9]*.py"))

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None,
                                reason="the docs extra is not installed (pip install '.[docs]'; the test extra has it)")


def _hook():
    """tools/docs_hook.py as a module (registered first: its dataclasses look their module up)."""
    name = "redkin_docs_hook"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, HOOK)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


# ----------------------------------------------------------------------------- CLI help lines


def _actions_without_help(parser, path):
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if isinstance(action, argparse._SubParsersAction):
            helped = {a.dest for a in action._choices_actions if a.help and a.help != argparse.SUPPRESS}
            for name, sub in action.choices.items():
                if name not in helped:
                    missing.append(f"{' '.join(path)} {name} (the command itself)")
                missing += _actions_without_help(sub, path + [name])
            continue
        if action.help == argparse.SUPPRESS:
            continue
        if not (action.help or "").strip():
            missing.append(f"{' '.join(path)} {'/'.join(action.option_strings) or action.dest}")
    return missing


def test_every_cli_option_of_every_command_has_a_help_line():
    from redkin.cli import build_parser

    parser = build_parser()
    assert _actions_without_help(parser, ["redkin"]) == []
    # the walk reaches every subcommand, nested ones included (it would find a missing help there)
    names = []

    def walk(p, path):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    names.append(" ".join(path + [name]))
                    walk(sub, path + [name])

    walk(parser, ["redkin"])
    assert {"redkin lfni", "redkin simulate workspace", "redkin simulate trajectory"} <= set(names)
    bare = argparse.ArgumentParser()
    bare.add_argument("--pose")
    assert _actions_without_help(bare, ["x"]) == ["x --pose"]


# ----------------------------------------------------------------------------- the tutorial runner


def test_tutorial_cells_outputs_and_figures_are_told_apart(tmp_path):
    hook = _hook()
    script = tmp_path / "01_demo.py"
    script.write_text('"""Demo title\n\nIntro text."""\nimport matplotlib.pyplot as plt\n\n'
                      "# %%\n# ## First\n# Some *text*.\nprint('one')\n\n"
                      "# %%\n# Second\nplt.plot([0, 1], [1, 0]); plt.savefig('fig.png'); open('data.csv', 'w').write('a'); open('.marker', 'w')\n"
                      "print('two')\n")
    work = tmp_path / "work"
    work.mkdir()
    doc, cells, seconds = hook.run_tutorial(script, work)
    assert doc.startswith("Demo title") and len(cells) == 3 and seconds > 0
    imports, first, second = cells
    assert "import matplotlib" in imports.code and imports.output == ""
    assert first.text == "## First\nSome *text*." and first.output == "one" and first.figures == []
    assert second.output == "two" and second.figures == ["fig.png"] and second.files == ["data.csv"]
    page = hook.tutorial_page(script, doc, cells)
    assert page.startswith("# Demo title") and "![fig.png](01_demo/fig.png)" in page and "`data.csv`" in page


def test_python_snippets_expand_no_shell_variables():
    """A Python block shown in the docs (a page's ```python fence, or one in a tutorial's comments)
    is pasted into Python, where "$USER" is not expanded: it would name a directory '$USER'."""
    blocks = []
    for path in [*(ROOT / "docs").glob("*.md"), *TUTORIALS]:
        text = path.read_text()
        if path.suffix == ".py":
            text = "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#") for line in text.splitlines()
                              if line.startswith("#"))
        blocks += [(path.name, b) for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)]
    assert len(blocks) >= 3
    bad = [(name, m) for name, b in blocks for m in re.findall(r"[\"'][^\"'\n]*\$[A-Za-z_{][^\"'\n]*[\"']", b)]
    assert not bad, bad


def test_the_tutorial_budget_is_cpu_time_so_a_loaded_machine_does_not_fail_the_build():
    """A build that took 204 s of wall time for 80 s of CPU (other jobs on the cores) passes; one over
    180 s of CPU fails naming each tutorial; the CPU clock counts a finished child's work."""
    import subprocess
    import sys

    hook = _hook()
    assert hook.budget_error({"01.py": 101.0, "02.py": 103.0}, {"01.py": 40.0, "02.py": 40.0}) is None
    message = hook.budget_error({"01.py": 150.0, "02.py": 90.0}, {"01.py": 120.0, "02.py": 70.0})
    assert "190 s of CPU time" in message and "01.py 120 s CPU (150 s wall)" in message
    before = hook._children_cpu()
    subprocess.run([sys.executable, "-c", "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass"],
                   check=True)
    assert hook._children_cpu() - before >= 0.25


def test_a_failing_tutorial_stops_the_build_and_a_missing_module_is_named(tmp_path):
    hook = _hook()
    script = tmp_path / "02_bad.py"
    script.write_text('"""Bad"""\n# %%\n# text\nraise SystemExit("deliberately broken")\n')
    with pytest.raises(hook.PluginError, match="deliberately broken"):
        hook.run_tutorial(script, tmp_path)
    source = '"""T"""\n# requires: redkin, no_such_module_for_redkin_docs\nimport redkin\n'
    assert hook.missing_modules(hook.requirements(source)) == ["no_such_module_for_redkin_docs"]


def test_sphinx_roles_in_docstrings_become_code_in_the_api_reference():
    spec = importlib.util.spec_from_file_location("redkin_docs_griffe", ROOT / "tools" / "docs_griffe.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = "see :func:`forward_kinematics` and :class:`~redkin.model.Manipulator`, :py:data:`redkin.FK_STATUS`; ``tol``"
    assert module.sphinx_roles_to_code(text) == "see `forward_kinematics` and `Manipulator`, `redkin.FK_STATUS`; ``tol``"
    # a unit in brackets after a bracket is not a reference link (an unresolved cross-reference breaks the build)
    assert module.escape_unit_brackets("t[k] [s], [lo, hi][m], `q[k] [m]`") == "t[k] \\[s], [lo, hi]\\[m], `q[k] [m]`"


# ----------------------------------------------------------------------------- the site


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", REDKIN_DOCS_REQUIRE_ALL="1")  # the test extra has every tutorial's needs
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--clean", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr
    return out, proc.stderr


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.images = [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("href", "src"):
            if a.get(key) and tag in ("a", "img", "link", "script", "source"):
                self.links.append((tag, a[key]))
        if tag == "img" and a.get("src"):
            self.images.append(a["src"])


def _parse(page: Path) -> _Links:
    p = _Links()
    p.feed(page.read_text(errors="replace"))
    return p


def _local(page: Path, url: str) -> Path | None:
    parts = urlsplit(url)
    if parts.scheme or parts.netloc or url.startswith(("#", "mailto:", "data:")):
        return None
    target = (page.parent / unquote(parts.path)).resolve()
    return target / "index.html" if target.is_dir() else target


def _not_blank_png(path: Path) -> bool:
    import matplotlib.image

    pixels = matplotlib.image.imread(path)
    return pixels.ndim >= 2 and min(pixels.shape[:2]) >= 50 and float(np.std(pixels[..., :3])) > 0.02


def test_the_site_builds_strict_with_every_page(site):
    out, log = site
    for page in ("index", "getting-started", "gallery", "cli", "model-files", "conventions", "method", "api/index",
                 "api/kinematics", *(f"tutorials/{t.stem}" for t in TUTORIALS)):
        assert (out / f"{page}.html").is_file(), page
    api = (out / "api" / "kinematics.html").read_text()
    assert "forward_kinematics" in api and ":func:" not in api  # docstrings rendered, roles rewritten
    m = re.search(r"tutorials: (\d+) scripts, ([\d.]+) s \(CPU ([\d.]+) s\)", log)
    assert m and int(m.group(1)) == len(TUTORIALS) == 4
    print(f"tutorials ran in {float(m.group(2)):.1f} s in total, {float(m.group(3)):.1f} s of CPU (budget 180 s of CPU)")
    assert float(m.group(3)) <= 180


def test_every_tutorial_ran_or_says_plainly_why_not(site):
    out, log = site
    hook = _hook()
    for script in TUTORIALS:
        page = (out / "tutorials" / f"{script.stem}.html").read_text()
        missing = hook.missing_modules(hook.requirements(script.read_text()))
        if missing:
            assert "Not run in this build" in page and missing[0] in page, script.name
            continue
        assert "Not run in this build" not in page and f"tutorial {script.name} ran in" in log
        assert "redkin-output" in page, f"{script.name}: no output shown"
        images = [unquote(src) for src in _parse(out / "tutorials" / f"{script.stem}.html").images
                  if src.startswith(script.stem + "/")]
        assert images, f"{script.name}: no figure shown"
        for src in images:
            assert _not_blank_png(out / "tutorials" / src), src


def test_the_gallery_shows_every_library_model_with_its_drawing_dof_and_gfni(site):
    from redkin.io import load_model, shipped_models
    from redkin.analysis.workspace import gfni

    out, _ = site
    html = (out / "gallery.html").read_text()
    images = [unquote(src) for src in _parse(out / "gallery.html").images]
    for name in shipped_models():
        assert f"gallery/{name}.png" in images, name
        assert _not_blank_png(out / "gallery" / f"{name}.png"), name
        model = load_model(name)
        assert f"{gfni(model)[0].value:.4f}" in html, name  # the value the page states is the one redkin computes
    assert html.count('id="') > len(shipped_models())


def test_every_local_link_and_image_of_the_site_resolves_to_a_file(site):
    out, _ = site
    broken, checked = [], 0
    for page in out.rglob("*.html"):
        if page.name == "404.html":  # a web server's error page: its links are site-absolute by design
            continue
        for tag, url in _parse(page).links:
            target = _local(page, url)
            if target is None:
                continue
            checked += 1
            if not target.is_file():
                broken.append(f"{page.relative_to(out)}: <{tag}> {url}")
    assert checked > 500 and broken == []


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Chromium is not installed (.ci/run installs it)")
@pytest.mark.parametrize("page", ["gallery.html", "tutorials/01_paper_study.html"])
def test_pages_show_their_images_in_headless_chromium(site, tmp_path, page):
    out, _ = site
    src = out / page
    # a copy of the page beside it (same relative links) that reports, once loaded, which images failed
    probe = src.with_name(f"_probe_{src.name}")
    check = ("<script>window.addEventListener('load', function () {"
             "var imgs = Array.prototype.slice.call(document.images);"
             "var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })"
             ".map(function (i) { return i.getAttribute('src'); });"
             "var d = document.createElement('pre'); d.id = 'redkin-image-check';"
             "d.textContent = JSON.stringify({total: imgs.length, broken: bad}); document.body.appendChild(d);"
             "});</script>")
    probe.write_text(src.read_text().replace("</body>", check + "</body>"))
    base = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2400", "--virtual-time-budget=10000"]
    try:
        dom = subprocess.run(base + ["--dump-dom", probe.as_uri()], check=True, timeout=120, capture_output=True, text=True).stdout
        shot = tmp_path / "page.png"
        subprocess.run(base + [f"--screenshot={shot}", src.as_uri()], check=True, timeout=120, capture_output=True)
    finally:
        probe.unlink()
    m = re.search(r'<pre id="redkin-image-check">(.*?)</pre>', dom)
    assert m, "the page did not finish loading"
    report = json.loads(m.group(1).replace("&quot;", '"'))
    assert report["total"] >= 3 and report["broken"] == [], report
    assert shot.read_bytes()[:4] == b"\x89PNG" and _not_blank_png(shot)
