"""The recipes, found and described without importing them: ``python -m recipes --list``.

A recipe is a module ``recipes/<name>.py`` (not private, not under ``recipes/common``) with an
``if __name__ == "__main__":`` block. Its description and chapter come from the first line of its
docstring, read with :mod:`ast`, so listing them imports neither torch nor the recipes themselves.
"""

from __future__ import annotations

import ast
import difflib
import re
from dataclasses import dataclass
from pathlib import Path

RECIPES_DIR = Path(__file__).resolve().parents[1]
OTHER = "Other"
_CHAPTER = re.compile(r"^\s*chapters?\s+(?P<ref>(?P<num>\d+)(?:\.\d+)*(?:\s*[-–]\s*\d+(?:\.\d+)*)?)\s*[:.,]?\s*",
                      re.IGNORECASE)


@dataclass(frozen=True)
class Recipe:
    name: str
    chapter: int | None  # None: the docstring names no chapter ("Other")
    ref: str  # what the docstring says: "3", "8.1", "2-3", "9.5-9.6"; "" without a chapter
    description: str

    @property
    def group(self) -> str:
        return OTHER if self.chapter is None else f"Chapter {self.chapter}"

    @property
    def sort_key(self) -> tuple:
        section = tuple(int(n) for n in re.findall(r"\d+", self.ref.split("-")[0].split("–")[0]))
        return (self.chapter is None, self.chapter or 0, section, self.name)


def _has_main_block(tree: ast.Module) -> bool:
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Compare):
            parts = [node.test.left, *node.test.comparators]
            names = {p.id for p in parts if isinstance(p, ast.Name)}
            values = {p.value for p in parts if isinstance(p, ast.Constant)}
            if names == {"__name__"} and values == {"__main__"} and isinstance(node.test.ops[0], ast.Eq):
                return True
    return False


def parse_summary(first_line: str) -> tuple[int | None, str, str]:
    """``"Chapter 8.1: Double DQN ..."`` → ``(8, "8.1", "Double DQN ...")``; no chapter → ``(None, "", line)``."""
    m = _CHAPTER.match(first_line)
    if not m:
        return None, "", first_line.strip().rstrip(".")
    return int(m["num"]), re.sub(r"\s+", "", m["ref"]), first_line[m.end():].strip().rstrip(".")


def find_recipes(directory: Path = RECIPES_DIR) -> list[Recipe]:
    """Every recipe in ``directory``, in book order (chapter, section, name)."""
    found = []
    for path in sorted(directory.glob("*.py")):
        if path.stem.startswith("_"):
            continue
        try:
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        except (OSError, SyntaxError, UnicodeDecodeError):
            continue
        if not _has_main_block(tree):
            continue
        doc = ast.get_docstring(tree) or ""
        first = doc.strip().splitlines()[0] if doc.strip() else ""
        chapter, ref, description = parse_summary(first)
        found.append(Recipe(path.stem, chapter, ref, description))
    return sorted(found, key=lambda r: r.sort_key)


def names(recipes: list[Recipe] | None = None) -> list[str]:
    return [r.name for r in (find_recipes() if recipes is None else recipes)]


def closest(name: str, candidates: list[str], n: int = 3) -> list[str]:
    """The known names closest to a mistyped one (``dqm`` → ``dqn``); hyphens count as underscores."""
    key = name.replace("-", "_").lower()
    return difflib.get_close_matches(key, candidates, n=n, cutoff=0.6)


def _where(r: Recipe) -> str:
    """' (§8.1)' where the docstring names a section or a span of chapters; "" for a whole chapter."""
    if not r.ref or r.ref == str(r.chapter):
        return ""
    return f" (chapters {r.ref})" if "." not in r.ref else f" (§{r.ref})"


def format_list(recipes: list[Recipe], prog: str = "./run.sh", default: str = "value_iteration") -> str:
    """The recipes grouped by chapter, one line each, then how to get a recipe's help and the default."""
    width = max((len(r.name) for r in recipes), default=0) + 2
    lines = [f"usage: {prog} [<recipe> [flags]]", "", "Recipes of The Art of Reinforcement Learning, by chapter:"]
    group = None
    for r in recipes:
        if r.group != group:
            group = r.group
            lines += ["", f"{group}:"]
        lines.append(f"  {r.name:<{width}}{r.description}{_where(r)}".rstrip())
    lines += ["",
              f"A recipe's own options and defaults:  {prog} <recipe> --help",
              f"Default command:                      ./run.sh   (runs {default} with its defaults)"]
    return "\n".join(lines)
