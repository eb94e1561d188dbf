"""Figures for papers: formats and resolution (viz.figures, planner.solve --plots), and the
optimizer-comparison figure's numbers, axis and stars against result.json (issue 28 item 5)."""

import functools
import json
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
from PIL import Image
from test_viz import PAPER_URDF, load, make_result

from planner.cli import hooks
from planner.cli.solve import main as solve
from planner.core.errors import PlannerError
from viz import figures, labels, plots


@pytest.fixture(scope="module")
def paper_result(tmp_path_factory):
    return make_result(tmp_path_factory.mktemp("paper"), PAPER_URDF)


def _refined(result, swarm=640, rollouts=2445, polish=None):
    """``result`` as exact reach records it: ``evaluations`` counts the refine's rollouts too."""
    result = dict(result)
    best = float(np.min(result["history"][-1]))
    refine = {"start_fitness": best, "fitness": best - 0.4, "evaluations": rollouts,
              "start": "swarm"}
    result.update(polish=polish, refine=refine, fitness=best - 0.4 + 1e-5 / 3,
                  evaluations=swarm + rollouts + (0 if polish is None else polish["evaluations"]))
    return result


# ---------------------------------------------------------------------------------------------
# Formats and resolution


@pytest.mark.slow
def test_pdf_and_svg_are_real_vector_files_and_reproducible(paper_result, tmp_path):
    result = load(paper_result)
    for format in ("pdf", "svg"):
        written = plots.write_figures([result, _refined(result)], tmp_path / format,
                                      format=format)
        assert {p.suffix for p in written} == {f".{format}"}
        assert "optimizer-comparison" in {p.stem for p in written}
        for path in written:
            data = path.read_bytes()
            assert len(data) > 5_000, path.name
            if format == "pdf":
                assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF"), path.name
            else:
                root = ElementTree.fromstring(data)  # parses as XML
                assert root.tag == "{http://www.w3.org/2000/svg}svg", path.name
                assert root.findall(".//{http://www.w3.org/2000/svg}path"), path.name
        again = plots.write_figures([result, _refined(result)], tmp_path / f"{format}-again",
                                    format=format)
        assert [p.read_bytes() for p in again] == [p.read_bytes() for p in written]


@pytest.mark.slow
def test_dpi_sets_the_png_size(paper_result, tmp_path, capsys):
    sizes = {}
    for dpi in (60, 120, 300):
        out = tmp_path / str(dpi)
        assert figures.main([str(paper_result), "--out", str(out), "--dpi", str(dpi)]) == 0
        sizes[dpi] = Image.open(out / "base-position.png").size
    assert sizes[120] == (840, 516)  # the default figure, 7 x 4.3 in
    assert sizes[60] == (420, 258) and sizes[300] == (2100, 1290)


@pytest.mark.parametrize("argv, message", [
    (["--format", "bmp"], "invalid choice: 'bmp'"),
    (["--format", "PDF"], "invalid choice: 'PDF'"),
    (["--dpi", "0"], "must be from 10 to 1200, got 0"),
    (["--dpi", "1201"], "must be from 10 to 1200"),
    (["--dpi", "1.5"], "must be an integer, got '1.5'"),
])
def test_viz_figures_refuses_a_bad_format_or_dpi(paper_result, tmp_path, capsys, argv, message):
    out = tmp_path / "figs"
    with pytest.raises(SystemExit) as exit_:
        figures.main([str(paper_result), "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert exit_.value.code == 2
    assert err.splitlines() == [err.strip()] and message in err, err
    assert not out.exists()


@pytest.mark.parametrize("argv, message", [
    (["--plots", "--format", "bmp"], "--format must be one of png, pdf, svg, got 'bmp'"),
    (["--plots", "--dpi", "0"], "--dpi must be from 10 to 1200, got 0"),
    (["--plots", "--dpi", "many"], "--dpi must be an integer, got 'many'"),
    (["--format", "pdf"], "--format: only for the figures of --plots; add --plots"),
    (["--dpi", "300"], "--dpi: only for the figures of --plots; add --plots"),
])
def test_solve_refuses_a_bad_format_or_dpi_before_any_work(tmp_path, capfd, monkeypatch, argv,
                                                           message):
    import planner.cli.solve as cli

    def no_search(*args, **kwargs):
        raise AssertionError("the search ran")

    monkeypatch.setattr(cli, "run_plan", no_search)
    out = tmp_path / "out"
    code = solve([*argv, "--generations", "1", "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 2
    assert err.splitlines() == [f"error: {message}"], err
    assert not out.exists()


def test_write_figures_refuses_bad_options_before_drawing(paper_result, tmp_path):
    for options in ({"format": "bmp"}, {"dpi": 0}, {"dpi": 120.5}, {"dpi": True}):
        with pytest.raises(PlannerError, match="figure (format|dpi)"):
            plots.write_figures([load(paper_result)], tmp_path / "figs", **options)
    assert not (tmp_path / "figs").exists()


def test_the_command_line_and_the_writer_accept_the_same_options():
    assert hooks.FIGURE_FORMATS == plots.FORMATS
    assert hooks.FIGURE_DPI == plots.DPI_RANGE
    assert figures.build_parser().parse_args(["r.json", "--out", "o"]).dpi == plots.DPI


def test_the_hook_binds_only_the_options_given():
    assert hooks.figure_writer("plan") is plots.write_figures  # as before: two arguments
    bound = hooks.figure_writer("plan", **hooks.check_figure_options("svg", "200"))
    assert isinstance(bound, functools.partial) and bound.func is plots.write_figures
    assert bound.keywords == {"format": "svg", "dpi": 200}
    assert hooks.check_figure_options() == {}
    assert hooks.figure_writer("sweep").__name__ == "save_map"  # the sweep's map: untouched
    with pytest.raises(PlannerError, match="does not take format"):
        hooks.figure_writer("sweep", format="pdf")


# ---------------------------------------------------------------------------------------------
# The comparison figure: legend = result.json's F, axis = what it says, stars drawn


def _legend_texts(fig):
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def test_comparison_legend_prints_the_fitness_of_result_json(paper_result):
    first = _refined(load(paper_result))
    first["fitness"] = 12.194847458976762  # a real plan's F; its history ends above it
    second = dict(load(paper_result), optimizer="sapso", fitness=3.14159265)
    texts = _legend_texts(plots.comparison_figure([first, second]))
    assert texts[0].endswith(", F = 12.1948")
    assert texts[1].endswith(", F = 3.14159")
    for result, text in zip((first, second), texts):
        assert text.endswith(f"F = {labels.number(result['fitness'])}")
        assert float(text.rsplit("= ", 1)[1]) == pytest.approx(result["fitness"], rel=1e-5)


def test_comparison_evaluations_spread_only_the_swarm(paper_result):
    result = _refined(load(paper_result), swarm=640, rollouts=2445)
    best = labels.best_so_far(labels.history(result))
    by_generation, by_evaluation = plots.comparison_figure([result]).axes
    swarm, step, plan = by_evaluation.get_lines()
    x = swarm.get_xdata()
    assert x[-1] == pytest.approx(640)  # not 640 + 2445: the rollouts are the refine's
    np.testing.assert_allclose(np.diff(x), 640 / best.size)  # evenly over the generations
    np.testing.assert_allclose(swarm.get_ydata(), best)
    np.testing.assert_allclose(step.get_xdata(), [640, 640 + 2445])  # the refine's own step
    np.testing.assert_allclose(step.get_ydata(), [best[-1], result["refine"]["fitness"]])
    assert step.get_linestyle() == ":"
    assert "swarm" in by_evaluation.get_xlabel() and "refine" in by_evaluation.get_xlabel()
    assert by_evaluation.get_xlim()[1] >= result["evaluations"]
    # the polish and the refine both ran: two steps, each over its own evaluations
    both = _refined(load(paper_result), swarm=640, rollouts=2445,
                    polish={"fitness": best[-1] - 0.1, "evaluations": 91})
    _, step, _ = plots.comparison_figure([both]).axes[1].get_lines()
    np.testing.assert_allclose(step.get_xdata(), [640, 731, 731 + 2445])


def test_comparison_draws_the_stars_its_label_promises(paper_result):
    plain = load(paper_result)  # swarm only: no polish, no refine
    refined = _refined(load(paper_result))
    fig = plots.comparison_figure([plain, refined])
    by_generation, by_evaluation = fig.axes
    assert "stars" in by_evaluation.get_xlabel()
    for ax, last_x in ((by_generation, lambda r: labels.generations(r, 30)[-1]),
                       (by_evaluation, lambda r: r["evaluations"])):
        stars = [line for line in ax.get_lines() if line.get_marker() == "*"]
        assert len(stars) == 2  # one per result
        curves = [line for line in ax.get_lines() if line.get_marker() != "*"
                  and line.get_linestyle() == "-"]
        for star, curve, result in zip(stars, curves, (plain, refined)):
            np.testing.assert_allclose(star.get_xydata(), [[last_x(result), result["fitness"]]])
            assert star.get_color() == curve.get_color()
    fig.canvas.draw()  # and they lie within the axes' limits, so they are seen
    for ax in fig.axes:
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        for star in (line for line in ax.get_lines() if line.get_marker() == "*"):
            (x, y), = star.get_xydata()
            assert x0 <= x <= x1 and y0 <= y <= y1


# ---------------------------------------------------------------------------------------------
# End to end: real plans


@pytest.mark.slow
def test_plots_in_pdf_and_the_comparison_of_real_plans(tmp_path, capsys):
    outs = [tmp_path / name for name in ("sapso", "pso")]
    for out in outs:
        code = solve(["--optimizer", out.name, "--generations", "1", "--workers", "1",
                      "--out", str(out), "--plots", "--format", "pdf", "--dpi", "200",
                      "--quiet"])
        assert code in (0, 3)
        written = sorted(p.name for p in (out / "figures").iterdir())
        assert written and all(name.endswith(".pdf") for name in written), written
        assert (out / "figures" / "ee-path.pdf").read_bytes().startswith(b"%PDF-")
    results = [json.loads((out / "result.json").read_text()) for out in outs]
    assert figures.main([*(str(out / "result.json") for out in outs), "--out",
                         str(tmp_path / "cmp"), "--format", "svg"]) == 0
    ElementTree.parse(tmp_path / "cmp" / "optimizer-comparison.svg")
    fig = plots.comparison_figure(results)
    for result, text in zip(results, _legend_texts(fig)):
        assert text.endswith(f"F = {result['fitness']:.6g}")
    swarms = [line for line in fig.axes[1].get_lines() if line.get_linestyle() == "-"]
    for result, swarm in zip(results, swarms):
        spent = sum(result[stage]["evaluations"] for stage in ("polish", "refine")
                    if result[stage])
        assert swarm.get_xdata()[-1] == pytest.approx(result["evaluations"] - spent)
        assert spent > 0  # the default plan's refine or polish ran
