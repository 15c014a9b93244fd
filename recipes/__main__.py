"""``python -m recipes [<recipe> [flags]]``: list the recipes by chapter, or run one (what ./run.sh calls).

    python -m recipes                          # the recipes, grouped by the book's chapters (also --list, --help)
    python -m recipes q_learning --num-runs 10 # exactly ``python -m recipes.q_learning --num-runs 10``

An unknown name is one line on stderr with the closest names, exit status 2. A known one runs as
``__main__`` through :func:`runpy.run_module`, as ``python -m recipes.<name>`` would: same ``sys.argv``,
same exit status and output, and ``__spec__`` names the recipe so multiprocessing's spawn re-imports it.
"""

import os
import runpy
import sys

from recipes.common import catalog

DEFAULT = "value_iteration"  # what ./run.sh runs without arguments
LIST_FLAGS = {"-h", "--help", "--list"}


def main(argv: list[str]) -> int:
    prog = os.environ.get("RECIPES_PROG") or "python -m recipes"  # run.sh sets it to ./run.sh
    recipes = catalog.find_recipes()
    if not argv or argv[0] in LIST_FLAGS:
        print(catalog.format_list(recipes, prog=prog, default=DEFAULT))
        return 0
    name, known = argv[0], catalog.names(recipes)
    if name in known:
        # runpy puts the module's file in sys.argv[0], as `python -m recipes.<name>` does, so the
        # recipe's --help names the same program and its flags are sys.argv[1:] as usual.
        sys.argv = [name, *argv[1:]]
        runpy.run_module(f"recipes.{name}", run_name="__main__", alter_sys=True)
        return 0
    what = "option" if name.startswith("-") else "recipe"
    close = [] if what == "option" else catalog.closest(name, known)
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    usage = f"; the recipe comes first: {prog} <recipe> {name}" if what == "option" else ""
    print(f"error: unknown {what} {name!r}{hint}{usage}; run {prog} --list to see the recipes", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
