"""The docs run as written: every command in README.md, CONTRIBUTING.md and docs/*.md
is run, in the order written, one page after the other in a folder of its own, and
every relative link (and every ``.md`` path named in backticks) resolves to a file.

What is run, from the code blocks (indented or fenced) of a page:

- a line ``formation-cosim SUBCOMMAND ...`` (SUBCOMMAND one of the CLI's: a line such
  as ``formation-cosim loader: ...`` is output, not a command), through the CLI in this
  process, as ``formation-cosim`` runs it;
- a line ``python ...`` in a subprocess of this Python, and a line ``cp SRC DST`` (a
  file a later command reads) as ``cp`` does;
- a ``python`` block (fenced or indented) that follows the marker
  ``<!-- doctest: python -->``, in one namespace per page; ``<!-- doctest: python,
  needs pandas -->`` runs it where pandas is installed (an optional extra) and, where it
  is not, checks that the example's first call says how to install it.

The documented substitutions (docs/testing.md):

- each page runs in a new folder under tmp_path holding links to the repository's
  folders (``examples/``, ``docs/``, ``benchmarks/``, ``orchestrator/`` ...), so that
  ``results/...`` and every file a command writes land there and a path into the
  repository reads as from a clone;
- ``--stop X`` becomes ``--stop $FORMATION_COSIM_DOCTEST_STOP`` (2 s unless set), and
  ``run``, ``paper``, ``compare`` and ``study`` without ``--stop`` get it appended: the
  paper's 160 s jobs and the studies run shortened, the same commands otherwise; and
  ``paper`` and ``compare`` without ``--t-settle`` get ``--t-settle`` half of it (the
  chattering window of 20 s on would be empty, which they refuse);
- the marker ``<!-- doctest: skip: REASON -->`` before a block leaves its commands out
  with that reason, shown in the page (installing, the test suite itself, benchmarks of
  minutes, a cluster at an address); ``SKIP`` below does the same for the pages whose
  owners have not placed the marker yet.
"""
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STOP = os.environ.get("FORMATION_COSIM_DOCTEST_STOP", "2")
PAGES = [p for p in [ROOT / "README.md", ROOT / "CONTRIBUTING.md",
                     *sorted((ROOT / "docs").glob("*.md"))] if p.is_file()]
# (not fmus/: a page's `build` writes into ./fmus/ of its folder, as a user's would,
# and never into the repository's fmus/build through a link)
LINKED = ["benchmarks", "blocks", "controllers", "docs", "examples",
          "orchestrator", "plant", "tests", "tools", "pyproject.toml"]
SHORTENED = {"run", "paper", "compare", "study"}
#: the chattering window of the shortened jobs that refuse an empty one (20 s by default)
SETTLED = {"paper", "compare"}
T_SETTLE = f"{float(STOP) / 2:g}"
MARKER = re.compile(r"<!--\s*doctest:\s*(python(?:, needs \w+)?|skip:\s*.*?)\s*-->")
#: (page, start of the command): why it is not run, for pages whose owners have not
#: yet placed a ``<!-- doctest: skip: ... -->`` marker
SKIP = {
    ("docs/studies.md", "python benchmarks/bench_study.py"):
        "a benchmark of minutes (docs/performance.md)",
    ("docs/studies.md", "formation-cosim study"): "studies.md's studies: the owner's tests",
    ("docs/networks.md", "formation-cosim run Dahlquist.fmu"):
        "needs the Reference FMUs (tests/reference_fmus.py)",
    ("docs/networks.md", "formation-cosim info Dahlquist.fmu"):
        "needs the Reference FMUs (tests/reference_fmus.py)",
    ("docs/networks.md", "formation-cosim run quarter_truck"):
        "needs OSP's quarter-truck example (tests/test_osp.py)",
}


@dataclass
class Block:
    line: int              # 1-based, of the block's first line
    lang: str              # "" for an indented block
    text: str
    marker: str            # "", "python", "python, needs MODULE" or "skip: REASON"


def blocks(page: Path):
    """The code blocks of ``page``, fenced and indented, with the marker before each."""
    out, lines, k, marker = [], page.read_text(encoding="utf-8").splitlines(), 0, ""
    while k < len(lines):
        line = lines[k]
        m = MARKER.search(line)
        if m:
            marker = m.group(1)
            k += 1
            continue
        fence = re.match(r"\s*(```+)\s*(\w*)", line)
        if fence:
            end = k + 1
            while end < len(lines) and not lines[end].strip().startswith(fence.group(1)):
                end += 1
            out.append(Block(k + 2, fence.group(2), "\n".join(lines[k + 1:end]), marker))
            k, marker = end + 1, ""
            continue
        indent = len(line) - len(line.lstrip())
        if line.strip() and indent >= 4 and (k == 0 or not lines[k - 1].strip()):
            end = k
            while end < len(lines) and (not lines[end].strip()
                                        or len(lines[end]) - len(lines[end].lstrip()) >= indent):
                end += 1
            body = [x[indent:] for x in lines[k:end]]
            out.append(Block(k + 1, "", "\n".join(body).rstrip(), marker))
            k, marker = end, ""
            continue
        if line.strip():
            marker = marker if line.lstrip().startswith("<!--") else ""
        k += 1
    return out


def subcommands():
    from orchestrator.cli import build_parser
    parser = build_parser()
    return set(next(a for a in parser._actions if a.choices and a.dest == "command").choices)


def steps(page: Path):
    """``(line, kind, what, skip reason or "")`` of every command of ``page``, in order."""
    names, rel, out = subcommands(), page.relative_to(ROOT).as_posix(), []
    for b in blocks(page):
        skip = b.marker[5:].strip() if b.marker.startswith("skip:") else ""
        if b.marker.startswith("python"):
            out.append((b.line, b.marker, b.text, skip))
            continue
        if b.lang not in ("", "sh", "bash", "console", "shell"):
            continue
        for n, line in enumerate(b.text.splitlines()):
            cmd = line.strip().removeprefix("$ ")
            words = cmd.split()
            if not words:
                continue
            is_cli = words[0] == "formation-cosim" and len(words) > 1 and words[1] in names
            is_py = words[0] in ("python", "python3")
            if words[0] == "cp" and len(shlex.split(cmd, comments=True)) == 3:
                out.append((b.line + n, "cp", cmd, skip))
            elif is_cli or is_py:
                why = skip or next((r for (p, start), r in SKIP.items()
                                    if p == rel and cmd.startswith(start)), "")
                out.append((b.line + n, "cli" if is_cli else "python-command", cmd, why))
    return out


def shortened(argv):
    """``argv`` with ``--stop`` replaced by the doc test's (appended where missing), and
    ``--t-settle`` within it for the jobs that need one."""
    argv, given = list(argv), False
    for k, a in enumerate(argv):
        if a == "--stop" and k + 1 < len(argv):
            argv[k + 1], given = STOP, True
        elif a.startswith("--stop="):
            argv[k], given = f"--stop={STOP}", True
    if argv and argv[0] in SHORTENED and not given:
        argv += ["--stop", STOP]
    if argv and argv[0] in SETTLED and not any(a.startswith("--t-settle") for a in argv):
        argv += ["--t-settle", T_SETTLE]
    return argv


def clone_like(folder: Path):
    for name in LINKED:
        (folder / name).symlink_to(ROOT / name)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_command_of_the_page_runs_as_written(page, tmp_path, monkeypatch, capsys):
    from orchestrator.cli import main
    todo = [s for s in steps(page) if not s[3]]
    if not todo:
        pytest.skip("no command to run on this page")
    clone_like(tmp_path)
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    namespace = {"__name__": "__doctest__"}
    rel = page.relative_to(ROOT).as_posix()
    for line, kind, what, _ in todo:
        where = f"{rel}:{line}: {what.splitlines()[0]}"
        if kind == "cli":
            argv = shortened(shlex.split(what, comments=True)[1:])
            code = main(argv)
            out, err = capsys.readouterr()
            assert code == 0, f"{where}\nexit {code}\n{err[-2000:]}"
            assert "Traceback" not in err, where
        elif kind == "cp":
            shutil.copy(*shlex.split(what, comments=True)[1:])
        elif kind == "python-command":
            argv = shlex.split(what, comments=True)
            argv = [sys.executable] + shortened(argv[1:])
            p = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                               timeout=120)
            assert p.returncode == 0, f"{where}\nexit {p.returncode}\n{p.stderr[-2000:]}"
        else:
            needs = kind.partition(", needs ")[2]
            if needs and importlib.util.find_spec(needs) is None:
                with pytest.raises(ImportError, match=rf'pip install -e "\.\[{needs}\]"'):
                    exec(compile(what, where, "exec"), dict(namespace))
                continue
            try:
                exec(compile(what, where, "exec"), namespace)
            except Exception as exc:       # the page's example failed: say which
                pytest.fail(f"{where}\n{type(exc).__name__}: {exc}")
            capsys.readouterr()


def test_the_doc_test_finds_the_readme_commands_and_python_examples():
    got = steps(ROOT / "README.md")
    cli = [w for _, kind, w, why in got if kind == "cli" and not why]
    assert "formation-cosim paper" in cli
    assert any(w.startswith("formation-cosim plot results/sb") for w in cli)
    assert any(kind == "python" and not why for _, kind, _, why in got)
    assert shortened(["run", "kinematic"]) == ["run", "kinematic", "--stop", STOP]
    assert shortened(["run", "x", "--stop", "160"]) == ["run", "x", "--stop", STOP]
    assert shortened(["info", "kinematic"]) == ["info", "kinematic"]
    assert shortened(["paper"]) == ["paper", "--stop", STOP, "--t-settle", T_SETTLE]


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
TICKED_MD = re.compile(r"`((?:docs/)[\w./-]+\.md|README\.md|CONTRIBUTING\.md)`")


def markdown_files():
    skip = {".git", ".venv", "results", "build", "mutants", "node_modules"}
    return sorted(p for p in ROOT.rglob("*.md")
                  if not skip & set(p.relative_to(ROOT).parts))


def test_every_relative_link_in_every_markdown_file_resolves_to_a_file():
    broken = []
    for page in markdown_files():
        text = page.read_text(encoding="utf-8")
        for m in LINK.finditer(text):
            target = m.group(1).split("#", 1)[0]
            if not target or re.match(r"[a-z][a-z0-9+.-]*:", target):
                continue                       # an anchor, http:, mailto: ...
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)}: ({m.group(1)})")
        for m in TICKED_MD.finditer(text):
            name = m.group(1)
            if not ((ROOT / name).exists() or (page.parent / name).exists()):
                broken.append(f"{page.relative_to(ROOT)}: `{name}`")
    assert not broken, "links to no file:\n" + "\n".join(broken)
