"""The README's generated tables: written from the committed results, and checked against them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from baselines import report

ROOT = Path(__file__).resolve().parent.parent


def test_the_committed_readme_tables_are_what_the_results_give() -> None:
    files = [str(ROOT / "README.md"), *map(str, sorted((ROOT / "docs").glob("*.md")))]
    assert report.main(["--check", *files, "--results", str(ROOT / "docs/results")]) == 0


def test_a_figure_typed_into_a_generated_table_is_caught_and_rewritten(tmp_path) -> None:
    text = (ROOT / "README.md").read_text()
    start = text.index("<!-- report:hard-suite -->")
    line = text.index("| elm |", start)
    edited = text[:line] + "| elm | 0.99 |" + text[line + len("| elm | 1.00 |") :]
    readme = tmp_path / "README.md"
    readme.write_text(edited)
    args = [str(readme), "--results", str(ROOT / "docs/results")]
    assert report.main(["--check", *args]) == 1
    assert report.main(args) == 0
    assert readme.read_text() == text


def test_a_marker_of_an_unknown_table_is_refused(tmp_path, capsys) -> None:
    readme = tmp_path / "README.md"
    readme.write_text("<!-- report:nope -->\n| x |\n<!-- /report -->\n")
    with pytest.raises(SystemExit) as info:
        report.main(["--check", str(readme), "--results", str(ROOT / "docs/results")])
    assert info.value.code == 2 and "report:nope" in capsys.readouterr().err


def test_an_empty_block_is_filled_and_leaves_the_text_after_it() -> None:
    text = "a\n<!-- report:vector-speed -->\n<!-- /report -->\nb\n<!-- report:coiled-speed -->\n<!-- /report -->\nc\n"
    out = report.render(text, ROOT / "docs/results")
    assert out.count("<!-- /report -->") == 2 and "\nb\n" in out and out.endswith("<!-- /report -->\nc\n")
    assert "| arms (6 links) |" in out and "| links | ms a control step |" in out
    assert report.render(out, ROOT / "docs/results") == out


def test_a_block_without_its_end_is_refused() -> None:
    text = "<!-- report:vector-speed -->\nold\n<!-- report:coiled-speed -->\n<!-- /report -->\n"
    with pytest.raises(ValueError, match="vector-speed"):
        report.render(text, ROOT / "docs/results")


def test_seed_statistics_are_rliable_s_and_repeat() -> None:
    mean, iqm, low, high = report.seed_interval([0.7, 0.8, 0.9])
    assert mean == pytest.approx(0.8) and iqm == pytest.approx(0.8)
    assert 0.7 - 1e-9 <= low < mean < high <= 0.9 + 1e-9  # within the seeds, by resampling them
    assert report.seed_interval([0.7, 0.8, 0.9]) == (mean, iqm, low, high)
    # rliable resamples with numpy's global generator; its state must not matter (from state 110
    # rliable alone gives another interval of these scores than from state 0), and it is kept.
    state = np.random.get_state()
    try:
        for seed in (0, 110):
            report._seed_interval.cache_clear()  # computed afresh from this global state
            np.random.seed(seed)
            assert report.seed_interval([0.7, 0.8, 0.9]) == (mean, iqm, low, high)
            np.testing.assert_array_equal(np.random.get_state()[1], np.random.RandomState(seed).get_state()[1])
    finally:
        np.random.set_state(state)


def test_one_run_is_shown_without_an_interval() -> None:
    rows = {"a": {"success_rate": "0.9"}, "b": {"success_rate": "0.7"}}
    assert report._over_seeds([{"label": "a"}], rows, "", "success_rate") == ["0.900", "-"]
    both = report._over_seeds([{"label": "a"}, {"label": "b"}], rows, "", "success_rate")
    assert both[0].startswith("0.800 [") and both[1] == "0.800"


def test_the_leaderboard_holds_only_recipes_of_three_seeds_and_the_recipe_table_the_rest() -> None:
    root = ROOT / "docs/results"
    runs, _ = report._seed_runs(root)
    counts = {key: len(mine) for key, mine in report._recipes_of(runs).items()}
    board, table = report.leaderboard(root), report.recipes(root)
    assert any(c < report.HEADLINE_SEEDS for c in counts.values())  # the split is tested on both kinds
    for (recipe, n_links), mine in report._recipes_of(runs).items():
        headline = len(mine) >= report.HEADLINE_SEEDS and n_links == 6
        assert all((f"`{Path(r['run']).name}`" in board) == headline for r in mine)
        assert f"| {recipe} | {n_links} | {len(mine)} |" in table
    assert any(n_links == 12 for _, n_links in counts)  # a recipe of another arm stays off the 6-link board
