"""Every code block of README.md and docs/*.md runs as written.

The rules (docs/design.md, "Code blocks in the docs"):

- A code block is fenced with its language. ```python and ```bash blocks run; ```text,
  ```toml, ```c, ```xml (and the other languages) are shown, not run. An indented code block
  fails this test: fence it (```text for equations).
- The blocks of one file run in document order in one fresh interpreter, in a fresh
  temporary folder that holds links to the repository's ``examples/``, ``src/``,
  ``benchmarks/`` and ``docs/``, with ``PYTHONPATH`` set to the repository's ``src``. A
  ```python block sees the names of the file's earlier python blocks (the file is one
  session); it runs as the file's ``__main__`` script, so a block that starts worker
  processes needs its ``if __name__ == "__main__":`` guard. A ```bash block runs through
  ``bash -e -o pipefail`` in the same folder, ``passivearm`` being ``python3 -m passivearm``.
- ``pip install`` is not run: a bash line that is a ``pip install`` (``python3 -m pip
  install ...``, ``pip install ...``) is dropped, and ``pip install ... && rest`` runs
  ``rest``. The test runs on the environment it is given.
- ``<!-- doctest: skip (reason) -->`` on the line before a block skips it; the reason is
  reported (``pytest -rs``) as one skipped test per block.
- ``<!-- doctest: quick: <code> -->`` on the line before a block runs ``<code>`` (in the
  block's language) instead: for a block that runs for minutes as written (a full
  benchmark, the whole paper). Keep the quick code the same command with smaller sizes.
- A document fails when a block exits non-zero or prints a traceback (a worker process that
  re-ran an unguarded block prints one and may still let the script exit 0).
- A block that stops on a missing optional extra (the one-line "needs the 'X' extra"
  message) is skipped with that line, on a machine without the extra.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN = ("python", "bash")
LINKED = ("examples", "src", "benchmarks", "docs")
MARKER = re.compile(r"^<!--\s*doctest:\s*(.*?)\s*-->\s*$")
SKIP = re.compile(r"^skip \((.+)\)$")
QUICK = re.compile(r"^quick:\s*(.+)$")
PIP = re.compile(r"^\s*(?:python3? -m )?pip install\b[^&;]*(?:&&\s*|$)")
NEEDS_EXTRA = re.compile(r"needs the '[\w,-]+' extra")
TIMEOUT = 600.0  # s, per document
TRACEBACK = "Traceback (most recent call last)"


@dataclass(frozen=True)
class Block:
    doc: Path
    line: int            # 1-based line of the block's first code line
    lang: str
    code: str
    skip: str | None     # the reason, when skipped
    quick: str | None    # the replacement code

    @property
    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def parse(doc: Path) -> tuple[list[Block], list[str]]:
    """The fenced blocks of ``doc`` and the problems found (indented code, bad markers)."""
    lines = doc.read_text().splitlines()
    blocks: list[Block] = []
    problems: list[str] = []
    i = 0
    pending: tuple[int, str] | None = None
    while i < len(lines):
        line = lines[i]
        m = MARKER.match(line)
        if m:
            if pending is not None:
                problems.append(f"{doc.name}:{pending[0] + 1}: doctest marker without a block")
            pending = (i, m.group(1))
            i += 1
            continue
        if line.startswith("```"):
            lang = line[3:].strip()
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            skip = quick = None
            if pending is not None:
                text = pending[1]
                if (s := SKIP.match(text)):
                    skip = s.group(1)
                elif (q := QUICK.match(text)):
                    quick = q.group(1)
                else:
                    problems.append(f"{doc.name}:{pending[0] + 1}: unknown doctest marker "
                                    f"{text!r} (skip (reason) or quick: <code>)")
                if lang not in RUN:
                    problems.append(f"{doc.name}:{pending[0] + 1}: doctest marker on a "
                                    f"```{lang} block, which does not run")
            if not lang:
                problems.append(f"{doc.name}:{i + 1}: a fenced block without a language "
                                "(```python, ```bash, ```text, ...)")
            blocks.append(Block(doc, i + 2, lang, "\n".join(lines[i + 1:j]), skip, quick))
            pending = None
            i = j + 1
            continue
        if line.strip():
            if pending is not None:
                problems.append(f"{doc.name}:{pending[0] + 1}: doctest marker not directly "
                                "before a block")
                pending = None
            if (line.startswith("    ") and (i == 0 or not lines[i - 1].strip())
                    and not _in_list(lines, i)):
                problems.append(f"{doc.name}:{i + 1}: an indented code block "
                                f"({line.strip()[:40]!r}): fence it with its language")
                while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                    i += 1
                continue
        i += 1
    return blocks, problems


def _in_list(lines: list[str], i: int) -> bool:
    """Whether indented line ``i`` continues a list item or a table (then it is no code)."""
    for k in range(i - 1, -1, -1):
        prev = lines[k]
        if not prev.strip():
            continue
        if prev.startswith("    "):
            continue
        return bool(re.match(r"\s*([-*+]|\d+\.)\s", prev))
    return False


def drop_pip(code: str) -> str:
    """``code`` without its ``pip install`` commands (the test runs on its environment)."""
    out = []
    for line in code.splitlines():
        stripped = PIP.sub("", line, count=1)
        if stripped != line and not stripped.strip():
            continue
        out.append(stripped)
    return "\n".join(out)


def script(doc: Path, blocks: list[Block]) -> str:
    """One Python script with each block at its own line of ``doc`` (tracebacks name the
    document's lines): python blocks as they are, bash blocks as a call that runs them."""
    n = len(doc.read_text().splitlines())
    out = [""] * (n + 2)
    out[0] = "from _doctest_bash import run_bash as __bash  # noqa"
    for b in blocks:
        if b.skip is not None or b.lang not in RUN:
            continue
        code = b.quick if b.quick is not None else b.code
        if b.lang == "bash":
            code = drop_pip(code)
            # guarded: worker processes that re-import the script (spawn) must not re-run it
            out[b.line - 1] = f"if __name__ == '__main__': __bash({b.where!r}, {code!r})"
        else:
            for k, text in enumerate(code.splitlines()):
                out[b.line - 1 + k] = text
    # line 1 holds the import; a first block can only start at line 2 (after its fence)
    return "\n".join(out)


BASH_RUNNER = '''"""Runs one bash block of a document (tests/test_docs_blocks.py)."""
import subprocess
import sys
import time

PRELUDE = 'passivearm() { python3 -m passivearm "$@"; }\\n'


def run_bash(where, code):
    t0 = time.perf_counter()
    rc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", PRELUDE + code]).returncode
    print(f"doctest: {where} bash {time.perf_counter() - t0:.1f} s", file=sys.stderr,
          flush=True)
    if rc:
        raise SystemExit(f"doctest: {where}: the bash block exited {rc}")
'''

PARSED = {doc: parse(doc) for doc in DOCS}
RUNNABLE = [doc for doc, (blocks, _) in PARSED.items()
            if any(b.lang in RUN and b.skip is None for b in blocks)]
SKIPPED = [b for blocks, _ in PARSED.values() for b in blocks if b.skip is not None]


def test_every_code_block_is_fenced_and_marked_right():
    problems = [p for _, found in PARSED.values() for p in found]
    assert not problems, "\n".join(problems)


def test_the_parser_finds_what_it_must():
    """The rules themselves: an indented block, a marker, pip lines."""
    tmp = ROOT / "tests" / "_doctest_probe.md"
    tmp.write_text("text\n\n    passivearm goto 1 2\n\n<!-- doctest: skip (real arm) -->\n"
                   "```bash\nx\n```\n<!-- doctest: quik: y -->\n```python\n1\n```\n"
                   "- a list\n\n    continued item\n")
    try:
        blocks, problems = parse(tmp)
    finally:
        tmp.unlink()
    assert [(b.lang, b.skip, b.line) for b in blocks] == [("bash", "real arm", 7),
                                                          ("python", None, 11)]
    assert len(problems) == 2
    assert "indented code block" in problems[0] and "unknown doctest marker" in problems[1]
    assert drop_pip("python3 -m pip install -e '.[x]' && passivearm robustness\n"
                    "pip install .\nls") == "passivearm robustness\nls"


@pytest.mark.parametrize("block", SKIPPED, ids=lambda b: b.where)
def test_skipped_block(block):
    pytest.skip(f"{block.where}: {block.skip}")


# one pytest-xdist work unit per document (tests/conftest.py): the documents run in their own
# interpreters, minutes of CPU in all, so they are spread over the workers
@pytest.mark.parametrize("doc", [pytest.param(d, marks=pytest.mark.xdist_group(
    f"docs:{d.relative_to(ROOT)}")) for d in RUNNABLE], ids=lambda d: str(d.relative_to(ROOT)))
def test_doc_blocks_run(doc, tmp_path):
    blocks, _ = PARSED[doc]
    for name in LINKED:
        (tmp_path / name).symlink_to(ROOT / name)
    (tmp_path / "_doctest_bash.py").write_text(BASH_RUNNER)
    path = tmp_path / f"{doc.stem}_md.py"
    path.write_text(script(doc, blocks))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), MPLBACKEND="Agg")
    # its own session: on a timeout the whole tree (worker processes too) is stopped
    proc = subprocess.Popen([sys.executable, path.name], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        pytest.fail(f"{doc.relative_to(ROOT)}: the blocks did not finish within {TIMEOUT:g} s "
                    "(a block that starts worker processes without its __main__ guard hangs "
                    f"so):\n{stderr[-3000:]}", pytrace=False)
    proc = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    # a traceback fails the document even when the script exits 0 (a worker process that
    # re-ran an unguarded block, an exception a library caught and printed)
    if proc.returncode or TRACEBACK in proc.stderr:
        out = (proc.stdout[-3000:] + "\n" + proc.stderr[-6000:]).strip()
        extra = NEEDS_EXTRA.search(proc.stderr)
        if extra and proc.returncode:
            pytest.skip(f"{doc.name}: {extra.group(0)}, not installed here")
        pytest.fail(f"{doc.relative_to(ROOT)}: a block failed as written "
                    f"(exit {proc.returncode}):\n{out}", pytrace=False)
