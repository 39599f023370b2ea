"""Issue 15, for the files the CLI writes besides results: `dytem plot -o`, `dytem run
--plot`, `dytem mesh -o/--plot/--report` never replace a file that dytem_fast did not
write (nor any folder) unless `--force`; the files it wrote carry a mark
(:mod:`dytem_fast.ownership`) and are replaced without it.

Each case checks the bytes on disk before and after, not our own code's opinion.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from dytem_fast import ownership  # noqa: E402
from dytem_fast.cli import app  # noqa: E402
from dytem_fast.plots import save_figure  # noqa: E402

from test_reliability import one_error_line, sweep_file  # noqa: E402

runner = CliRunner()
FORMATS = [".png", ".pdf", ".svg", ".eps"]


def users_figure(path: Path) -> bytes:
    """A figure the user made with matplotlib itself (no dytem_fast mark)."""
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    fig.savefig(path)
    plt.close(fig)
    return path.read_bytes()


@pytest.mark.parametrize("suffix", FORMATS)
def test_our_figures_are_recognised_and_the_users_are_not(tmp_path, suffix):
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    ours = tmp_path / f"ours{suffix}"
    save_figure(fig, ours)
    plt.close(fig)
    assert ownership.is_own_figure(ours)
    theirs = tmp_path / f"theirs{suffix}"
    users_figure(theirs)
    assert not ownership.is_own_figure(theirs)
    # the mark alone is not enough: the file must also start as its format does
    fake = tmp_path / f"fake{suffix}"
    fake.write_text("notes: " + ownership.FIGURE_CREATOR)
    assert not ownership.is_own_figure(fake)
    link = tmp_path / f"link{suffix}"
    link.symlink_to(ours)
    assert not ownership.is_own_figure(link)


@pytest.fixture(scope="module")
def results_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plot")
    path = sweep_file(folder)
    res = runner.invoke(app, ["sweep", str(path)])
    assert res.exit_code == 0, res.output
    return folder / "res.parquet"


def test_dytem_plot_refuses_a_users_file_and_replaces_its_own(results_file, tmp_path):
    victim = tmp_path / "holiday.png"
    before = users_figure(victim)
    one_error_line(runner.invoke(app, ["plot", str(results_file), "-o", str(victim)]),
                   "output", str(victim), "--force")
    assert victim.read_bytes() == before
    notes = tmp_path / "notes.png"  # not even an image
    notes.write_text("my notes")
    one_error_line(runner.invoke(app, ["plot", str(results_file), "-o", str(notes)]), "notes.png")
    assert notes.read_text() == "my notes"
    res = runner.invoke(app, ["plot", str(results_file), "-o", str(victim), "--force"])
    assert res.exit_code == 0, res.output
    assert victim.read_bytes() != before and ownership.is_own_figure(victim)
    res = runner.invoke(app, ["plot", str(results_file), "-o", str(victim)])  # ours now
    assert res.exit_code == 0, res.output


def test_dytem_plot_never_replaces_a_folder(results_file, tmp_path):
    folder = tmp_path / "photos.png"
    folder.mkdir()
    (folder / "a.jpg").write_bytes(b"jpeg")
    for extra in ([], ["--force"]):
        one_error_line(runner.invoke(app, ["plot", str(results_file), "-o", str(folder), *extra]),
                       "photos.png", "folder")
    assert (folder / "a.jpg").read_bytes() == b"jpeg"


def test_dytem_plot_default_path_beside_the_results_is_checked_too(results_file, tmp_path):
    default = results_file.with_suffix(".png")
    default.write_text("someone's file")
    try:
        one_error_line(runner.invoke(app, ["plot", str(results_file)]), str(default))
        assert default.read_text() == "someone's file"
    finally:
        default.unlink()


def test_dytem_run_plot_refuses_a_users_file(tmp_path):
    victim = tmp_path / "fig.pdf"
    before = users_figure(victim)
    args = ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "2", "--record-cycles", "1",
            "--plot", str(victim)]
    one_error_line(runner.invoke(app, args), "--plot", "fig.pdf")
    assert victim.read_bytes() == before
    assert runner.invoke(app, args + ["--force"]).exit_code == 0
    assert ownership.is_own_figure(victim)
    assert runner.invoke(app, args).exit_code == 0


def test_dytem_mesh_outputs_refuse_the_users_files_and_replace_their_own(tmp_path):
    kubo = str(Path(__file__).parents[1] / "sweeps" / "kubo_gears.toml")
    table, plot, report = tmp_path / "t.csv", tmp_path / "m.svg", tmp_path / "r.json"
    engagement = tmp_path / "t_engagement.csv"
    args = ["mesh", kubo, "-o", str(table), "--plot", str(plot), "--report", str(report)]
    for victim, key in ((table, "output"), (engagement, "output"), (plot, "--plot"),
                        (report, "--report")):
        victim.write_text("a,b\n1,2\n" if victim.suffix == ".csv" else '{"mine": 1}')
        before = {p: p.read_bytes() for p in tmp_path.iterdir()}
        one_error_line(runner.invoke(app, args), key, victim.name)
        assert {p: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing written
        victim.unlink()
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert ownership.is_own_mesh_table(table) and ownership.is_own_engagement_csv(engagement)
    assert ownership.is_own_figure(plot) and ownership.is_own_report(report)
    assert "single_pair_max [N/m]" in json.loads(report.read_text())
    res = runner.invoke(app, args)  # all four are ours now
    assert res.exit_code == 0, res.output
    parquet = tmp_path / "t.parquet"
    assert runner.invoke(app, ["mesh", kubo, "-o", str(parquet)]).exit_code == 0
    assert ownership.is_own_mesh_table(parquet)
    assert runner.invoke(app, ["mesh", kubo, "-o", str(parquet)]).exit_code == 0


@pytest.mark.parametrize("name", ["fig.xyz", "fig"])
def test_a_figure_path_without_a_figure_suffix_is_refused_before_the_run(tmp_path, results_file, name):
    """An unknown suffix failed in matplotlib after the run (exit 3); no suffix made
    matplotlib write NAME.png, a file the overwrite check had not looked at."""
    target = tmp_path / name
    users = tmp_path / f"{name}.png"
    users.write_text("the user's")
    for args in (["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "2",
                  "--record-cycles", "1", "--plot", str(target)],
                 ["plot", str(results_file), "-o", str(target)]):
        res = runner.invoke(app, args)
        one_error_line(res, name, ".png", ".svg")
        assert res.stdout == ""  # refused before the run
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{name}.png"]
    assert users.read_text() == "the user's"


def test_dytem_run_history_suffix_is_checked_before_the_run(tmp_path):
    """-o without .parquet/.csv was refused only after the point had run."""
    res = runner.invoke(app, ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "2",
                              "--record-cycles", "1", "-o", str(tmp_path / "hist.txt")])
    one_error_line(res, "output", "hist.txt", ".parquet")
    assert res.stdout == "" and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["plot", "peaks"])
def test_plot_and_peaks_of_a_table_that_is_not_a_sweeps_are_one_error_line(tmp_path, command):
    """A plain Parquet file and a `dytem run -o` history ended in KeyError (exit 3)."""
    import pandas as pd

    plain = tmp_path / "plain.parquet"
    pd.DataFrame({"a": [1.0, 2.0]}).to_parquet(plain)
    hist = tmp_path / "hist.parquet"
    assert runner.invoke(app, ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "2",
                               "--record-cycles", "1", "-o", str(hist)]).exit_code == 0
    for path in (plain, hist):
        one_error_line(runner.invoke(app, [command, str(path)]), "results", path.name, "rpm")
    assert not (tmp_path / "plain.png").exists() and not (tmp_path / "hist.png").exists()
