"""Every command block of README.md and docs/*.md runs, as written, in a fresh folder: a doc that drifts
from the tool (an option renamed, a run id changed, a step missing) fails here.

A command block is a fenced block marked ```sh (or bash). The blocks of one file run in order in one
shell (`set -e`: the first failing command fails the test, named with its line), in a temporary folder,
with `heaparchive` on PATH and `. .venv/bin/activate` putting it there as the Quick start's venv does.
Not run (docs/user-guide.md, "The docs are tested"):
- a block preceded by the line `<!-- doc-test: skip (reason) -->` (long, needs root or a server, recursive);
- a line ending with `# doc-test: skip` (a placeholder such as your own pipeline file).
After the blocks, every file they left in the folder must be one `.gitignore` ignores, so that following
the docs in a clone leaves `git status` clean.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SKIP_BLOCK = re.compile(r"^<!--\s*doc-test:\s*skip\b.*-->\s*$")
SKIP_LINE = re.compile(r"#\s*doc-test:\s*skip\b")
FENCE = re.compile(r"^```(\w*)\s*$")


def command_blocks(path: Path) -> list[tuple[int, list[str], bool]]:
    """(first line number, lines, skipped) of each ```sh/```bash block of a Markdown file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        if m.group(1) in ("sh", "bash"):
            k = i - 1
            while k >= 0 and not lines[k].strip():
                k -= 1
            out.append((i + 2, lines[i + 1:j], k >= 0 and bool(SKIP_BLOCK.match(lines[k]))))
        i = j + 1
    return out


def script_of(path: Path) -> str:
    """One bash script: each run block's lines, each line announced (so a failure names its doc line)."""
    parts = ["set -eo pipefail"]
    for first, body, skipped in command_blocks(path):
        if skipped:
            continue
        for n, line in enumerate(body, start=first):
            if not line.strip() or line.lstrip().startswith("#") or SKIP_LINE.search(line):
                continue
            parts.append(f"echo {shlex.quote(f'+ {path.name}:{n}: {line}')} >&2")
            parts.append(line)
    return "\n".join(parts) + "\n"


def _environment(tmp: Path) -> dict:
    """`heaparchive` on PATH (this interpreter, these sources), and `.venv/bin/activate` that puts it there."""
    bin_dir = tmp / ".venv" / "bin"
    bin_dir.mkdir(parents=True)
    exe = bin_dir / "heaparchive"
    exe.write_text(f"#!/bin/sh\nexec {sys.executable} -m heaparchive \"$@\"\n")
    exe.chmod(0o755)
    (bin_dir / "activate").write_text(f'export PATH="{bin_dir}:$PATH"\n')
    env = {k: v for k, v in os.environ.items() if not k.startswith("HEAPARCHIVE_")}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    return env


def test_skip_markers_are_read(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("t\n```sh\necho one\necho two  # doc-test: skip\n```\n<!-- doc-test: skip (long) -->\n"
                   "```sh\nexit 3\n```\n```python\nraise\n```\n")
    assert [(n, s) for n, _, s in command_blocks(doc)] == [(3, False), (8, True)]
    script = script_of(doc)
    assert "echo one" in script and "echo two" not in script and "exit 3" not in script
    quoted = tmp_path / "q.md"
    quoted.write_text("```sh\necho 'a > b' \"c\"  # it's\n```\n")
    res = subprocess.run(["bash", "-c", script_of(quoted)], cwd=tmp_path, capture_output=True, text=True)
    assert res.stdout == "a > b c\n" and "q.md:2: echo 'a > b'" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.md", "q.md"]  # the echo of a line redirects nothing


def test_a_drifted_doc_fails(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("```sh\nheaparchive runs --no-such-option\n```\n")
    res = subprocess.run(["bash", "-c", script_of(doc)], cwd=tmp_path, env=_environment(tmp_path),
                         capture_output=True, text=True)
    assert res.returncode == 2 and "d.md:2" in res.stderr


@pytest.mark.slow
@pytest.mark.docs
@pytest.mark.parametrize("doc", [d for d in DOCS if any(not s for _, _, s in command_blocks(d))],
                         ids=lambda d: d.name)
def test_doc_commands_run(doc, tmp_path):
    env = _environment(tmp_path)
    res = subprocess.run(["bash", "-c", script_of(doc)], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=900)
    last = [ln for ln in res.stderr.splitlines() if ln.startswith("+ ")][-1:]
    assert res.returncode == 0, f"{doc.name}: failed at {last}:\n{res.stderr[-3000:]}\n{res.stdout[-2000:]}"
    left = sorted(p.name + ("/" if p.is_dir() else "") for p in tmp_path.iterdir() if p.name != ".venv")
    ignored = subprocess.run(["git", "check-ignore", "--no-index", "--stdin"], cwd=REPO, input="\n".join(left),
                             capture_output=True, text=True).stdout.split()
    assert sorted(set(left) - set(ignored)) == [], "outputs of the docs that .gitignore does not ignore"
