"""benchmarks/tables.py: every generated table in README.md and docs/ matches its data in docs/results/ (a
re-measurement that is not regenerated fails here), the region parser, and what each data file says about how it
was made."""

import json

import pytest

from benchmarks import tables
from benchmarks.common import RESULTS


def test_every_generated_table_is_up_to_date_with_its_data(capsys):
    assert tables.main(["--check"]) == 0, capsys.readouterr().err


def test_regions_are_found_and_filled_between_their_markers():
    text = ("# Page\n\nbefore\n<!-- generated: a -->\nold a\n<!-- /generated: a -->\nmiddle\n"
            "<!-- generated: b -->\n<!-- /generated: b -->\nafter\n")
    assert [name for name, _, _ in tables.regions(text)] == ["a", "b"]
    name, start, end = tables.regions(text)[0]
    assert text[start:end] == "\nold a\n"
    new = tables.fill(text, lambda n: f"table {n}")
    assert new == ("# Page\n\nbefore\n<!-- generated: a -->\n\ntable a\n\n<!-- /generated: a -->\nmiddle\n"
                   "<!-- generated: b -->\n\ntable b\n\n<!-- /generated: b -->\nafter\n")
    assert tables.fill(new, lambda n: f"table {n}") == new  # filling twice changes nothing


@pytest.mark.parametrize("text, message", [
    ("<!-- generated: a -->\nno end\n", "region 'a' has no closing"),
    ("<!-- generated: a -->\n<!-- generated: b -->\n<!-- /generated: b -->\n<!-- /generated: a -->\n",
     "region 'b' opens inside region 'a'"),
])
def test_a_broken_region_is_one_clear_error(text, message):
    with pytest.raises(tables.RegionError, match=message):
        tables.regions(text)


def test_a_table_out_of_date_with_its_data_fails_the_check_naming_file_and_region(tmp_path, capsys):
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: deep_sea -->\n| stale |\n<!-- /generated: deep_sea -->\n")
    assert tables.main(["--check", str(page)]) == 1
    err = capsys.readouterr().err
    assert "page.md: region 'deep_sea' is out of date with its data" in err
    assert "| stale |" in page.read_text()  # --check changes nothing
    assert tables.main([str(page)]) == 0 and tables.main(["--check", str(page)]) == 0
    # unwrapped: where the line under the table breaks depends on the relative path from the page to docs/results/,
    # so on where the checkout and the tmp folder lie
    text = " ".join(page.read_text().split())
    assert "| N | method |" in text and "[deep_sea.jsonl](" in text and "python -m benchmarks.deep_sea" in text


def test_an_unknown_table_name_fails_the_check(tmp_path, capsys):
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: no_such_table -->\n<!-- /generated: no_such_table -->\n")
    assert tables.main(["--check", str(page)]) == 1
    assert "unknown table 'no_such_table'" in capsys.readouterr().err


@pytest.mark.parametrize("name", list(tables.TABLES))
def test_every_table_renders_from_the_data_files(name):
    out = tables.render(name, RESULTS.parent / "page.md")  # as on a docs/ page (render only reads the data)
    made = " ".join(out.split("\n\n")[-1].split())  # the paragraph under the table, unwrapped
    assert out.startswith("| ") and made.startswith("Made by `python -m benchmarks.tables` from [")
    assert all(len(line) <= 120 for line in out.split("\n") if not line.startswith("|"))  # pages' line limit


def test_every_data_file_says_how_it_was_made():
    files = sorted(RESULTS.rglob("*.json")) + sorted(RESULTS.rglob("*.jsonl"))
    assert len(files) >= 15
    for path in files:
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()] \
            if path.suffix == ".jsonl" else [json.loads(path.read_text())]
        for r in records:  # a field may be null where it was not recorded, never absent
            missing = {"command", "date", "commit", "machine"} - set(r)
            assert not missing, f"{path.name} lacks {sorted(missing)}"


def test_a_region_inside_a_list_item_keeps_its_indentation():
    text = "- an item:\n\n  <!-- generated: a -->\n  <!-- /generated: a -->\n- next\n"
    assert tables.fill(text, lambda n: "| x |\n|---|") == (
        "- an item:\n\n  <!-- generated: a -->\n\n  | x |\n  |---|\n\n  <!-- /generated: a -->\n- next\n")


def test_the_every_line_table_finds_each_runs_rows_by_its_directory(monkeypatch):
    """A tic-tac-toe setting's row per seed, and alphazero_eval_simulations' rows for its run directories (the
    latest per simulation count, made after the run): the losing moves seed by seed; settings without such rows are
    left out."""
    from benchmarks.alphazero_runs import run_dir

    def run(label, seed, date="2"):
        return {"label": label, "board": "3x3 k3", "seed": seed, "command": "python -m recipes.alphazero",
                "date": date}

    def line(label, seed, sims, losing, date="3", absolute=False):
        where = run_dir(label, seed) if absolute else run_dir(label, seed).relative_to(tables.ROOT)
        return {"run_dir": str(where), "simulations": sims, "losing_moves": losing, "positions": 300,
                "opponent": "perfect play, every line", "command": "python -m benchmarks.x", "date": date}

    files = {"alphazero_gumbel_runs.jsonl": [run("a", 0), run("a", 1), run("b", 0), run("c", 0, "5")],
             "alphazero_eval_simulations.jsonl": [
                 line("a", 0, 8, 5, "2"), line("a", 0, 8, 0), line("a", 1, 8, 2, absolute=True),
                 line("a", 1, 32, 0), line("c", 0, 8, 1, "4"), {"run_dir": "x", "rung": 1000}]}
    monkeypatch.setattr(tables, "load_rows", lambda name: files[name])
    made = tables.Made()
    text = tables.t_alphazero_every_line(made).splitlines()
    assert text[0] == "| Setting | Seeds | losing moves at 8 simulations | losing moves at 32 simulations |"
    # seed 0's older row replaced; b has no rows; c's row is of an earlier run in that directory
    assert text[2:] == ["| a | seeds 0, 1 | 2 on seed 1 | none |"]
    assert "<a setting's run directories> --simulations 8 32" in made.line("results/")
