"""Every ```bash, ```sh and ```python block of README.md and docs/**/*.md runs, so an example that breaks fails CI.

One test per block, named ``<file>:<line of its opening fence>``. Blocks of any other language (text, console,
toml, ...) are not run. The line right before a block may hold one marker:

    <!-- test: args --total-frames 2000 -->
        bash: the arguments are appended to each command that runs a recipe (``./run.sh <recipe> ...``,
        ``python -m recipes.<name> ...``, ``python -m recipes <name> ...``), so the example runs at a small budget;
    <!-- test: set total_frames=2000 num_runs=2 -->
        python: each ``name=<number>`` in the code (a keyword argument; the number may be a tuple or list of
        numbers) gets the value; each name must occur at least once;
    <!-- test: not run: <reason> -->
        not executed (at most MAX_NOT_RUN such blocks in all, each with its reason).

A marker that is malformed, of the wrong kind for its block's language, or not right before a block fails a test.

Where a block runs: in a fresh temporary copy of the repository's files (a few MB: no .git, no outputs or caches;
``.venv`` is a symlink to the real one), with that copy as cwd and on PYTHONPATH and the venv's ``bin`` first on PATH.
So ``./run.sh``, ``python -m recipes.x`` and ``from recipes import x`` work as the README says them, unchanged, while
everything a block writes (``runs/``, ``wandb/``, videos, ``site/``, benchmark JSON, a regenerated page) lands in the
copy, never in the repository. (Symlinked files would not do: a script that rewrites a file would write through.)
A bash block runs under ``set -e`` (the first failing line fails the test, and is named); a python block runs as a
script. Each block runs alone, in its own process, with OMP_NUM_THREADS=1 and wandb offline.
"""

import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN_LANGUAGES = {"bash": "bash", "sh": "bash", "python": "python"}
MAX_NOT_RUN = 8
BLOCK_TIMEOUT_S = 120
INSIDE = "ART_OF_RL_CODE_BLOCK"  # set while a block runs: a block that runs ./test.sh does not run the blocks again
# What the mirror leaves out: outputs and caches (a block makes its own), and the git and venv directories.
NOT_MIRRORED = {".git", ".venv", "runs", "wandb", "videos", "site", "__pycache__", ".pytest_cache", ".ruff_cache",
                ".import_linter_cache", "MUJOCO_LOG.TXT"}

FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})[ \t]*(?P<info>[^`]*?)[ \t]*$")
MARKER = re.compile(r"^\s*<!--\s*test:\s*(?P<body>.*?)\s*-->\s*$")
NUMBER = r"[-+]?(?:\d[\d_]*(?:\.[\d_]*)?|\.\d[\d_]*)(?:[eE][-+]?\d+)?"
_SEQUENCE = rf"\s*(?:{NUMBER}\s*,\s*)*(?:{NUMBER}\s*,?\s*)?"  # the inside of a tuple or list of numbers
NUMBERS = rf"(?:{NUMBER}|\({_SEQUENCE}\)|\[{_SEQUENCE}\])"


class MarkerError(ValueError):
    pass


@dataclass
class Block:
    path: str  # relative to the root it was collected from
    line: int  # 1-based line of the opening fence
    language: str  # the info string's first word, lower case ("" for none)
    code: str
    marker: str | None = None  # "args", "set" or "not run"; None: no marker
    argument: str = ""  # the marker's text after its kind
    errors: list[str] = field(default_factory=list)  # what is wrong with the marker, if anything

    @property
    def id(self) -> str:
        return f"{self.path}:{self.line}"

    @property
    def runs(self) -> bool:
        return self.language in RUN_LANGUAGES


def parse_marker(body: str) -> tuple[str, str]:
    """``args ...`` / ``set ...`` / ``not run: ...`` → (kind, argument)."""
    if m := re.fullmatch(r"args\s+(\S.*)", body):
        return "args", m.group(1)
    if m := re.fullmatch(r"set\s+(\S.*)", body):
        for pair in m.group(1).split():
            if not re.fullmatch(rf"[A-Za-z_]\w*={NUMBERS}", pair):
                raise MarkerError(f"set: {pair!r} is not name=<number>")
        return "set", m.group(1)
    if m := re.fullmatch(r"not run:\s*(.*)", body):
        if not m.group(1):
            raise MarkerError("not run: the reason is missing")
        return "not run", m.group(1)
    raise MarkerError(f"unknown marker {body!r} (expected 'args <args>', 'set name=value ...' or 'not run: <reason>')")


def parse_markdown(text: str, path: str) -> tuple[list[Block], list[str]]:
    """The fenced blocks of one markdown text, and the problems with its markers (a marker on no block)."""
    lines = text.splitlines()
    blocks, problems, i = [], [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            if MARKER.match(lines[i]) and not (i + 1 < len(lines) and FENCE.match(lines[i + 1])):
                problems.append(f"{path}:{i + 1}: a test marker must be the line right before a code block")
            i += 1
            continue
        indent, fence = m.group("indent"), m.group("fence")
        language = (m.group("info").split() or [""])[0].lower().lstrip(".{").rstrip("}")
        body, j = [], i + 1
        close = re.compile(rf"^[ \t]*{re.escape(fence[0])}{{{len(fence)},}}[ \t]*$")
        while j < len(lines) and not close.match(lines[j]):
            line = lines[j]
            body.append(line[len(indent):] if line.startswith(indent) else line.lstrip())
            j += 1
        block = Block(path, i + 1, language, "\n".join(body) + "\n")
        marker = MARKER.match(lines[i - 1]) if i > 0 else None
        if marker:
            try:
                block.marker, block.argument = parse_marker(marker.group("body"))
            except MarkerError as e:
                block.errors.append(str(e))
            if block.marker == "args" and RUN_LANGUAGES.get(language) != "bash":
                block.errors.append(f"'args' is for bash blocks, not {language or 'an unlabelled one'}")
            if block.marker == "set" and RUN_LANGUAGES.get(language) != "python":
                block.errors.append(f"'set' is for python blocks, not {language or 'an unlabelled one'}")
            if block.marker == "not run" and not block.runs:
                block.errors.append(f"'not run' on a {language or 'unlabelled'} block, which never runs anyway")
        blocks.append(block)
        i = j + 1
    return blocks, problems


def doc_files(root: Path = ROOT) -> list[Path]:
    files = [root / "README.md"] if (root / "README.md").exists() else []
    return files + sorted((root / "docs").rglob("*.md"))


def collect(root: Path = ROOT) -> tuple[list[Block], list[str]]:
    blocks, problems = [], []
    for f in doc_files(root):
        b, p = parse_markdown(f.read_text(encoding="utf-8"), f.relative_to(root).as_posix())
        blocks += b
        problems += p
    return blocks, problems


# --- what a marker does to a block -------------------------------------------------------------------------------

def _unquoted(line: str):
    """Yields (index, char, quoted) for each character of a shell line."""
    quote, escaped = None, False
    for k, c in enumerate(line):
        if escaped:
            escaped = False
            yield k, c, True
            continue
        if c == "\\" and quote != "'":
            escaped = True
            yield k, c, True
            continue
        if quote:
            if c == quote:
                quote = None
            yield k, c, True
            continue
        if c in "'\"":
            quote = c
            yield k, c, True
            continue
        yield k, c, False


def _strip_comment(line: str) -> tuple[str, str]:
    """(code, comment) of one shell line: the comment starts at an unquoted ``#`` at the start or after a blank."""
    for k, c, quoted in _unquoted(line):
        if c == "#" and not quoted and (k == 0 or line[k - 1] in " \t"):
            return line[:k], line[k:]
    return line, ""


def _segments(code: str) -> list[tuple[int, int]]:
    """The spans of the simple commands of a line, split at unquoted ``|``, ``&``, ``;`` (and ``||``, ``&&``)."""
    spans, start = [], 0
    for k, c, quoted in _unquoted(code):
        if c in "|&;" and not quoted:
            spans.append((start, k))
            start = k + 1
    spans.append((start, len(code)))
    return spans


LEADING = {"do", "then", "else", "time", "exec", "nohup", "env", "command", "!", "{", "("}


def runs_recipe(command: str) -> bool:
    """Whether a simple command runs a recipe: ./run.sh <recipe>, python -m recipes.<name>, python -m recipes <name>."""
    try:
        words = shlex.split(command)
    except ValueError:
        return False
    while words and (words[0] in LEADING or re.fullmatch(r"[A-Za-z_]\w*=.*", words[0])):
        words = words[1:]
    if len(words) >= 2 and os.path.basename(words[0]) == "run.sh":
        return re.fullmatch(r"[A-Za-z_]\w*", words[1]) is not None
    if len(words) >= 3 and re.fullmatch(r"python(3(\.\d+)?)?", os.path.basename(words[0])) and words[1] == "-m":
        if words[2].startswith("recipes."):
            return True
        return words[2] == "recipes" and len(words) >= 4 and re.fullmatch(r"[A-Za-z_]\w*", words[3]) is not None
    return False


def logical_lines(code: str) -> list[str]:
    """The shell lines of a block, a line ending in a backslash joined with the next."""
    out, pending = [], ""
    for line in code.splitlines():
        if line.rstrip().endswith("\\") and not _strip_comment(line)[1]:
            pending += line.rstrip()[:-1] + " "
            continue
        out.append(pending + line)
        pending = ""
    if pending:
        out.append(pending)
    return out


def add_args(code: str, args: str) -> tuple[str, int]:
    """The bash block with ``args`` appended to each command that runs a recipe; and how many got them."""
    out, count = [], 0
    for line in logical_lines(code):
        body, comment = _strip_comment(line)
        pieces, last = [], 0
        for start, end in _segments(body):
            segment = body[start:end]
            if runs_recipe(segment):
                stripped = segment.rstrip()
                pieces.append(body[last:start] + stripped + " " + args + segment[len(stripped):])
                count += 1
            else:
                pieces.append(body[last:end])
            last = end
        pieces.append(body[last:])
        out.append("".join(pieces) + (" " if comment and not body.endswith((" ", "\t")) else "") + comment)
    return "\n".join(out) + "\n", count


def set_values(code: str, assignments: str) -> str:
    """The python block with each ``name=<number>`` of ``assignments`` put in place of the one in the code."""
    for pair in assignments.split():
        name, value = pair.split("=", 1)
        pattern = re.compile(rf"(?<![\w.])({re.escape(name)}\s*=\s*){NUMBERS}(?![\w.])")
        code, n = pattern.subn(lambda m: m.group(1) + value, code)
        if n == 0:
            raise MarkerError(f"set {pair}: the block has no {name}=<number> to replace")
    return code


def prepared(block: Block) -> tuple[str, str]:
    """(interpreter, source) of a block with its marker applied."""
    kind = RUN_LANGUAGES[block.language]
    code = block.code
    if block.marker == "args":
        code, n = add_args(code, block.argument)
        if n == 0:
            raise MarkerError(f"args {block.argument}: the block runs no recipe to append them to")
    elif block.marker == "set":
        code = set_values(code, block.argument)
    if kind == "bash":
        trap = "trap 'echo \"code block: this line failed (exit $?): $BASH_COMMAND\" >&2' ERR\n"
        code = "set -e\n" + trap + code
    return kind, code


# --- running a block ---------------------------------------------------------------------------------------------

def mirror(root: Path, dest: Path) -> None:
    """Copies ``root``'s files under ``dest`` but outputs and caches; ``.venv`` is linked, not copied."""
    for here, dirs, files in os.walk(root):
        rel = Path(here).relative_to(root)
        dirs[:] = [d for d in dirs if d not in NOT_MIRRORED and not d.endswith(".egg-info")
                   and (rel / d).as_posix() != "benchmarks/out"]
        (dest / rel).mkdir(exist_ok=True)
        for f in files:
            if f not in NOT_MIRRORED:
                shutil.copy2(Path(here) / f, dest / rel / f)
    if (root / ".venv").exists():
        os.symlink(root / ".venv", dest / ".venv")


def block_env(cwd: Path) -> dict[str, str]:
    env = dict(os.environ)
    venv_bin = Path(sys.prefix) / "bin"
    env.update(PATH=f"{venv_bin}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=sys.prefix, PYTHONPATH=str(cwd),
               OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", WANDB_MODE="offline", WANDB_SILENT="true")
    env[INSIDE] = "1"
    env.pop("PYTHONHOME", None)
    return env


def run_block(block: Block, tmp: Path, root: Path = ROOT, timeout_s: float = BLOCK_TIMEOUT_S):
    """Runs a block in a mirror of ``root`` under ``tmp``; returns the CompletedProcess (stdout and stderr merged)."""
    kind, code = prepared(block)
    cwd = tmp / "repo"
    cwd.mkdir()
    mirror(root, cwd)
    script = cwd / ("code_block.sh" if kind == "bash" else "code_block.py")
    script.write_text(code, encoding="utf-8")
    argv = ["bash", script.name] if kind == "bash" else [str(Path(sys.prefix) / "bin" / "python"), script.name]
    proc = subprocess.Popen(argv, cwd=cwd, env=block_env(cwd), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        return subprocess.CompletedProcess(argv, 124, out + f"\n[timed out after {timeout_s:.0f} s]")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    try:  # what the block left running (a Ray instance, a server) goes with it
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    return subprocess.CompletedProcess(argv, proc.returncode, out)


def tail(text: str, lines: int = 40) -> str:
    return "\n".join(text.splitlines()[-lines:])


BLOCKS, PROBLEMS = collect()
RUNNABLE = [b for b in BLOCKS if b.runs and b.marker != "not run" and not b.errors]


# --- the documentation's blocks ----------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.timeout(BLOCK_TIMEOUT_S + 60)
@pytest.mark.parametrize("block", RUNNABLE, ids=[b.id for b in RUNNABLE])
def test_code_block_runs(block, tmp_path):
    if os.environ.get(INSIDE):
        pytest.skip("inside a code block's own test run")
    result = run_block(block, tmp_path)
    assert result.returncode == 0, f"{block.id} exited {result.returncode}:\n{tail(result.stdout)}"


def test_markers_are_well_formed():
    bad = [f"{b.id}: {e}" for b in BLOCKS for e in b.errors] + PROBLEMS
    for b in BLOCKS:
        if b.runs and b.marker in ("args", "set") and not b.errors:
            try:
                prepared(b)
            except MarkerError as e:
                bad.append(f"{b.id}: {e}")
    assert not bad, "\n".join(bad)


def test_few_blocks_are_left_unrun_and_each_says_why():
    skipped = [b for b in BLOCKS if b.marker == "not run"]
    assert all(b.argument.strip() for b in skipped)
    listing = "\n".join(f"{b.id}: {b.argument}" for b in skipped)
    assert len(skipped) <= MAX_NOT_RUN, f"{len(skipped)} blocks are not run (at most {MAX_NOT_RUN}):\n{listing}"


def test_the_readme_has_blocks_that_run():
    assert any(b.path == "README.md" for b in RUNNABLE), "no bash or python block of README.md is collected"


# --- the parser and the markers, on a made-up page ---------------------------------------------------------------

PAGE = '''# A page

```bash
./run.sh q_learning --num-runs 2   # a comment
```

<!-- test: args --total-frames 100 -->
```bash
python -m recipes.dqn --seed 1 | tail -n 1 && echo "python -m recipes.ppo" # quoted: not a command
.venv/bin/python -m recipes ppo --env x \\
    --seed 2
echo done
```

<!-- test: set total_frames=500 seeds=(0,) -->
```python
train(Config(total_frames=60_000, seeds=(0, 1, 2), lr=3e-4), n_total_frames=7)
```

<!-- test: not run: needs a cluster -->
```sh
ray start --head
```

```text
not code
```

1. In a list:

   ```Python title="x.py"
   print("indented")
   ```

```console
$ ./run.sh
```
'''


def test_parser_finds_each_block_with_its_language_line_and_marker(tmp_path):
    (tmp_path / "docs" / "part").mkdir(parents=True)
    (tmp_path / "README.md").write_text(PAGE)
    (tmp_path / "docs" / "part" / "page.md").write_text("text\n\n~~~sh\necho hi\n~~~\n")
    blocks, problems = collect(tmp_path)
    assert not problems
    assert [(b.id, b.language, b.marker) for b in blocks] == [
        ("README.md:3", "bash", None), ("README.md:8", "bash", "args"), ("README.md:16", "python", "set"),
        ("README.md:21", "sh", "not run"), ("README.md:25", "text", None), ("README.md:31", "python", None),
        ("README.md:35", "console", None), ("docs/part/page.md:3", "sh", None)]
    assert [b.runs for b in blocks] == [True, True, True, True, False, True, False, True]
    assert blocks[3].argument == "needs a cluster" and blocks[5].code == 'print("indented")\n'
    assert not any(b.errors for b in blocks)


def test_args_go_to_each_recipe_command_and_nowhere_else():
    blocks, _ = parse_markdown(PAGE, "README.md")
    _, code = prepared(blocks[1])
    lines = code.splitlines()
    assert lines[2] == ('python -m recipes.dqn --seed 1 --total-frames 100 | tail -n 1 && echo "python -m recipes.ppo" '
                        '# quoted: not a command')
    assert lines[3] == ".venv/bin/python -m recipes ppo --env x      --seed 2 --total-frames 100"
    assert lines[4] == "echo done" and lines[0] == "set -e"
    assert add_args("./run.sh q_learning --num-runs 2   # c\n./run.sh --list\n", "--x 1")[0] == (
        "./run.sh q_learning --num-runs 2 --x 1   # c\n./run.sh --list\n")
    assert add_args("for s in 0 1; do python -m recipes.dqn --seed $s; done\n", "--x 1")[1] == 1
    with pytest.raises(MarkerError, match="runs no recipe"):
        prepared(parse_markdown("<!-- test: args --x 1 -->\n```bash\necho hi\n```\n", "p.md")[0][0])


def test_set_replaces_the_numbers_it_names():
    blocks, _ = parse_markdown(PAGE, "README.md")
    _, code = prepared(blocks[2])
    assert code == "train(Config(total_frames=500, seeds=(0,), lr=3e-4), n_total_frames=7)\n"
    with pytest.raises(MarkerError, match="no epochs"):
        set_values("f(total_frames=5)\n", "epochs=1")
    assert set_values("f(x = 1.5e3, y=2)\n", "x=7") == "f(x = 7, y=2)\n"


@pytest.mark.parametrize("marker, error", [
    ("<!-- test: skip -->\n```bash\necho\n```", "unknown marker"),
    ("<!-- test: not run: -->\n```bash\necho\n```", "reason is missing"),
    ("<!-- test: set x=abc -->\n```python\nf(x=1)\n```", "not name=<number>"),
    ("<!-- test: args --x 1 -->\n```python\nf(x=1)\n```", "'args' is for bash"),
    ("<!-- test: set x=1 -->\n```bash\necho\n```", "'set' is for python"),
    ("<!-- test: not run: why -->\n```text\nhi\n```", "never runs anyway"),
])
def test_a_bad_marker_is_an_error(marker, error):
    blocks, _ = parse_markdown(marker + "\n", "p.md")
    assert any(error in e for e in blocks[0].errors), blocks[0].errors


def test_a_marker_away_from_a_block_is_an_error():
    _, problems = parse_markdown("<!-- test: not run: why -->\n\n```bash\necho\n```\n", "p.md")
    assert problems == ["p.md:1: a test marker must be the line right before a code block"]


def test_a_block_runs_in_a_mirror_and_leaves_the_tree_alone(tmp_path):
    root = tmp_path / "root"
    (root / "pkg").mkdir(parents=True)
    (root / "pkg" / "__init__.py").write_text("X = 41\n")
    (root / "run.sh").write_text('#!/usr/bin/env bash\ncd "$(dirname "${BASH_SOURCE[0]}")"\necho "$@" > ran.txt\n')
    (root / "run.sh").chmod(0o755)
    ok = Block("p.md", 1, "bash", './run.sh q_learning --seed 3\nmkdir -p runs && python -c "import pkg; '
               'print(pkg.X + 1)" > runs/out.txt\ntest "$OMP_NUM_THREADS" = 1 && test "$WANDB_MODE" = offline\n')
    work = tmp_path / "work"
    work.mkdir()
    result = run_block(ok, work, root=root)
    assert result.returncode == 0, result.stdout
    assert (work / "repo" / "runs" / "out.txt").read_text() == "42\n"
    assert (work / "repo" / "ran.txt").read_text() == "q_learning --seed 3\n"
    assert sorted(p.name for p in root.iterdir()) == ["pkg", "run.sh"]
    assert not (work / "repo" / "pkg" / "__init__.py").is_symlink()
    failing = Block("p.md", 1, "bash", "echo one\nfalse  # this fails\necho never\n")
    (work / "again").mkdir()
    result = run_block(failing, work / "again", root=root)
    assert result.returncode != 0 and "never" not in result.stdout and "this line failed" in result.stdout
    python = Block("p.md", 1, "python", "X = 41\nimport pkg\nassert pkg.X == 41 and X == 5\n", "set", "X=5")
    (work / "py").mkdir()
    assert run_block(python, work / "py", root=root).returncode == 0
    slow = Block("p.md", 1, "bash", "sleep 30\n")
    (work / "slow").mkdir()
    assert run_block(slow, work / "slow", root=root, timeout_s=1).returncode == 124
