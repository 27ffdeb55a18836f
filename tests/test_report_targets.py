"""The targets block, the glossary, the HTML and the figures of the reports (issue 17,
"Reports"): each finding as a check on small constructed tables (no solve, no run)."""

from __future__ import annotations

import inspect
import math
import re
import sys
import types
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.core import kinds as registry
from experiments.core.config import ExperimentConfig
from experiments.core.experiment_files import load_config, resolve_experiment
from experiments.reporting.compare import TIMING
from experiments.reporting.glossary import GLOSSARY, glossary_markdown, terms_used
from experiments.reporting.html import markdown_to_html
from experiments.reporting.targets import (
    TARGETS_TABLE,
    Measurement,
    Target,
    targets_markdown,
    targets_table,
)
from experiments.reporting.tools import dof_labels, finish_angle_panels, panel_grid, pyplot
from ocp.model import dof_table

plt = pyplot()


class FigureSink:
    """Stands in for a RunContext where a test inspects the figures a report draws."""

    def __init__(self) -> None:
        self.figures: dict[str, object] = {}

    def add_figure(self, name: str, figure) -> None:
        self.figures[name] = figure


# ----------------------------------------------------------------------------- targets


@pytest.mark.parametrize(
    ("rule", "bound", "value", "expected"),
    [
        ("<", None, 4.9, True),
        ("<", None, 5.0, False),
        ("<=", None, 5.0, True),
        (">", 0.0, 1e-9, True),
        (">", 0.0, 0.0, False),
        (">=", None, 5.0, True),
        (">=", None, 4.99, False),
    ],
)
def test_a_target_is_met_by_its_rule(rule, bound, value, expected):
    t = Target("x", "x", 5.0, rule, "", "Fig. 0", bound=bound)
    assert t.met(value) is expected


def test_an_approximate_target_is_met_within_its_tolerance_both_ways():
    t = Target("r", "r", 0.77, "~", "", "Fig. 3-7", tolerance=0.1)
    assert t.met(0.67) and t.met(0.87) and t.met(0.77)
    assert not t.met(0.66) and not t.met(0.88)
    assert t.met(float("nan")) is None and t.met(float("inf")) is None
    assert t.rule_text() == "~ 0.77 (+- 0.1)"


def test_bad_targets_are_refused_in_one_line():
    with pytest.raises(ValueError, match="rule"):
        Target("x", "x", 1.0, "==", "", "Fig. 0")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tolerance"):
        Target("x", "x", 1.0, "~", "", "Fig. 0")


def test_every_kind_declares_targets_and_its_report_writes_the_block():
    for kind in registry.kind_names():
        registry.kind_module(kind)
        targets = registry.kind_targets(kind)
        assert targets and all(isinstance(t, Target) for t in targets), kind
        report = inspect.getsource(sys.modules[f"experiments.kinds.{kind}.report"])
        assert "report_targets(ctx, TARGETS" in report or (
            "report_targets(" in report and "TARGETS," in report
        ), kind
        names = [t.name for t in targets]
        assert len(names) == len(set(names)), kind
        assert all(
            re.search(r"(Fig\.|Table|eq\.) \d|docs/spec\.md \d|issue \d+", t.source)
            for t in targets
        ), kind


def test_the_targets_table_computes_met_and_missed_from_the_measurements():
    measurements = [
        Measurement("mean_deviation", 6.2, "sequential, 1 x K*", "thumb CMC"),
        Measurement("mean_deviation", 4.0, "ocp, 1 x K*", "never shown"),
        Measurement("torque_error_p99", 0.1, "sequential, 1 x K*"),
        Measurement("coactivation_stiffness_r", 0.2, "sequential", "why"),
    ]
    table = targets_table(registry.kind_targets("movement_cmes"), measurements)
    status = dict(zip(table.target + "|" + table.case, table.status, strict=True))
    assert status["mean_deviation|sequential, 1 x K*"] == "missed"
    assert status["mean_deviation|ocp, 1 x K*"] == "met"
    assert status["torque_error_p99|sequential, 1 x K*"] == "met"
    assert status["coactivation_stiffness_r|sequential"] == "missed"
    assert status["desired_measured_r|"] == "not measured"  # declared, not measured
    reasons = dict(zip(table.case + table.target, table.reason, strict=True))
    assert reasons["sequential, 1 x K*mean_deviation"] == "thumb CMC"
    assert reasons["ocp, 1 x K*mean_deviation"] == ""  # a reason only where missed
    declared = [t.name for t in registry.kind_targets("movement_cmes")]
    assert list(table.target.drop_duplicates()) == declared
    with pytest.raises(ValueError, match="no target 'nope'"):
        targets_table(registry.kind_targets("movement_cmes"), [Measurement("nope", 1.0)])
    block = targets_markdown(table)
    assert block.startswith("## Targets against the seed")
    assert "2 met, 2 missed, 1 not measured" in block
    assert "| **missed** | thumb CMC |" in block


def _grasp_config():
    return load_config(resolve_experiment("grasp.yaml"), [])


def _movement_tables(levels=("any", "1")) -> dict[str, pd.DataFrame]:
    """Tables of one movement, two cDOFs (wrist flexion, thumb CMC flexion), two levels."""
    dofs = ["flexion_r", "cmc_flexion_r"]
    key = {"movement": "grasp/neutral", "method": "sequential"}
    tracking = pd.DataFrame(
        [
            {**key, "stiffness": k, "dof": d, "controlled": True, "motion": "dynamic",
             "mean_abs_dev_pct_rom": dev, "max_abs_dev_pct_rom": 2 * dev}
            for k in levels
            for d, dev in zip(dofs, (2.0, 12.0), strict=True)
        ]
    )  # fmt: skip
    time = np.repeat(np.arange(10) / 100, len(dofs))
    frames = []
    for k in levels:
        error = np.where(np.tile(dofs, 10) == "cmc_flexion_r", 3.0, 0.01)
        k_star = 0.7 if k == "1" else np.nan
        coact = np.linspace(0.0, 0.2, time.size)
        frames.append(
            pd.DataFrame(
                {"time": time, **key, "stiffness": k, "dof": np.tile(dofs, 10),
                 "error_pct_max_static_torque": error, "k_desired": k_star,
                 "k_measured": 0.1 + coact * (1 if k == "1" else -5), "coactivation": coact}
            )
        )  # fmt: skip
    per_frame = pd.concat(frames, ignore_index=True)
    diagnostics = pd.DataFrame(
        [
            {"variant": "joint damping x 0.1", "stiffness": k, "mean_abs_dev_pct_rom": 3.0,
             "torque_error_p99_pct": 0.05}
            for k in levels
        ]
    )  # fmt: skip
    return {
        "tracking": tracking,
        "torque_error": per_frame.drop(columns=["k_desired", "k_measured", "coactivation"]),
        "stiffness": per_frame.drop(columns=["error_pct_max_static_torque"]),
        "diagnostics": diagnostics,
    }


def test_movement_targets_are_measured_on_the_tables_with_reasons_from_diagnostics():
    from experiments.kinds.movement_cmes.report import target_measurements

    table = targets_table(
        registry.kind_targets("movement_cmes"),
        target_measurements(_grasp_config(), _movement_tables()),
    )
    deviation = table[table.target == "mean_deviation"].set_index("case")
    assert deviation.measured.to_dict() == {'sequential, "any"': 7.0, "sequential, 1 x K*": 7.0}
    assert set(deviation.status) == {"missed"}
    reason = deviation.loc["sequential, 1 x K*", "reason"]
    assert "worst cDOF thumb CMC flexion (12.00%); without it 2.00%" in reason
    assert "joint damping x 0.1 3.00%" in reason
    torque = table[table.target == "torque_error_p99"].iloc[0]
    assert torque.measured == pytest.approx(3.0) and torque.status == "missed"
    assert "worst cDOF thumb CMC flexion (3.000%); without it 0.010%" in torque.reason
    # +1 at 1 x K*, -1 at "any": the seed pools the levels with stiffness rows only
    r = table[table.target == "coactivation_stiffness_r"].iloc[0]
    stiffness = _movement_tables()["stiffness"]
    pooled = [
        np.corrcoef(part.coactivation, part.k_measured)[0, 1]
        for _, part in stiffness[stiffness.stiffness != "any"].groupby("dof")
    ]
    assert r.measured == pytest.approx(np.mean(pooled)) and r.measured == pytest.approx(1.0)


def test_a_missed_movement_target_is_diagnosed_from_the_model_at_hand():
    """Issue 26 item 6: myoelbow's missed torque target was explained by "thumb CMC torque
    unreachable", on a model with no thumb. A reason now names the run's own worst cDOF
    (here its only one), and says nothing of a thumb or of fingers the model does not have."""
    from experiments.kinds.movement_cmes.report import target_measurements
    from experiments.kinds.movement_cmes.run import Config

    config = Config.model_validate(
        {"name": "el", "kind": "movement_cmes", "model": "myoelbow", "movements": ["grasp"]}
    )
    tables = _movement_tables()
    for name in ("tracking", "torque_error", "stiffness"):  # one cDOF: the elbow
        frame = tables[name]
        frame = frame[frame.dof == "cmc_flexion_r"].assign(dof="r_elbow_flex")
        tables[name] = frame.reset_index(drop=True)
    table = targets_table(
        registry.kind_targets("movement_cmes"), target_measurements(config, tables)
    )
    missed = table[table.status == "missed"]
    assert {"mean_deviation", "torque_error_p99"} <= set(missed.target)
    for reason in missed.reason:
        assert "thumb" not in reason.lower() and "finger" not in reason.lower(), reason
    torque = missed[missed.target == "torque_error_p99"].iloc[0]
    assert torque.reason.startswith("its one cDOF r_elbow_flex: 3.000%"), torque.reason


# ----------------------------------------------------------------------------- glossary


def test_every_glossary_term_is_found_by_its_own_pattern():
    in_context = {"r": "mean r = 0.2", "u": "input u = 1", "p99": "p99"}
    for term in GLOSSARY:
        text = in_context.get(term.term, term.term)
        names = [text, *(n.strip() for n in text.split(","))]
        assert all(re.search(term.pattern, n) for n in names), term.term


def test_the_glossary_defines_the_terms_a_report_uses_and_only_those():
    text = 'Deviation in % of ROM at the cDOFs, stiffness "any" and 1 x K*; CMEs with FV and ECC.'
    used = {t.term for t in terms_used(text)}
    assert {"ROM", "cDOF", '"any"', "K*", "CME", "FV", "ECC"} <= used
    assert "Jc" not in used and "RMSE" not in used
    section = glossary_markdown(text)
    assert section.startswith("## Glossary")
    assert glossary_markdown("no jargon here") == ""


def test_every_dof_of_the_model_table_has_a_readable_label():
    table = dof_table("myohand_r")
    labels = dof_labels("myohand_r")
    assert set(labels) == set(table.dof) and len(set(labels.values())) == len(labels)
    assert labels["flexion_r"] == "wrist flexion"
    assert labels["mcp2_flexion_r"] == "index MCP flexion"
    assert dof_labels("/no/such/model.xml") == {}


# ----------------------------------------------------------------------------- HTML


def test_the_html_has_real_tables_in_scrolling_boxes_and_no_raw_html(tmp_path):
    markdown = (
        "# t\n\nOne description\nover two lines.\n\n| a | b |\n| --- | --- |\n| 1 | 2 |\n\n"
        "<script>alert(1)</script>\n"
    )
    page = markdown_to_html(markdown, tmp_path, "t")
    assert page.count("<table>") == 1 and '<div class="table"><table>' in page
    assert ".table{overflow-x:auto" in page  # a wide table scrolls inside its box
    assert "<p>One description\nover two lines.</p>" in page  # one paragraph
    assert "<script>" not in page and "&lt;script&gt;" in page


def _toy_kind() -> types.ModuleType:
    """A kind that reports one target (declared under its name for the test)."""
    module = types.ModuleType("toy_targets_kind")

    class Config(ExperimentConfig):
        kind: Literal["toy_targets"]

    def report(config, tables, ctx) -> None:
        from experiments.reporting.targets import report_targets

        value = float(tables["values"].x.mean())
        measured = [Measurement("mean_x", value, "all", "x is big"), Measurement("loop", 1.0)]
        report_targets(ctx, module.TARGETS, measured)
        ctx.summary("console line")
        ctx.report("## Findings\n\nDeviation in % of ROM.")

    def run(config, ctx) -> None:
        table = pd.DataFrame({"x": [1.0, 2.0, 9.0]})
        ctx.write_table("values", table)
        report(config, {"values": table}, ctx)

    module.Config, module.run, module.report = Config, run, report
    module.TARGETS = (
        Target("mean_x", "mean of x", 3.0, "<", "", "Fig. 1-1"),
        Target("loop", "loop time", 2.0, "<", "ms", "Fig. 1-2", timing=True),
    )
    return module


def test_a_run_writes_the_targets_table_and_block_at_the_top(
    tmp_path, monkeypatch, capsys, install_kind
):
    install_kind("toy_targets", _toy_kind())
    (tmp_path / "toy.yaml").write_text("name: toy\nkind: toy_targets\ndescription: a\n  b\n")
    assert main(["run", str(tmp_path / "toy.yaml"), "--out", str(tmp_path), "--quiet"]) == 0
    folder = tmp_path / "toy"
    table = pd.read_parquet(folder / f"{TARGETS_TABLE}.parquet")
    assert table.status.tolist() == ["missed"] and table.measured.tolist() == [4.0]
    assert (folder / f"{TARGETS_TABLE}.csv").is_file()
    timing = pd.read_parquet(folder / "seed_targets_timing.parquet")  # wall time: apart
    assert timing.target.tolist() == ["loop"] and "seed_targets_timing" in TIMING
    report = (folder / "report.md").read_text()
    heads = [line for line in report.splitlines() if line.startswith("## ")]
    assert heads[:3] == ["## Targets against the seed", "## Summary", "## Findings"]
    assert heads[-1] == "## Glossary" and "- `ROM`:" in report and "`FV`" not in report
    page = (folder / "report.html").read_text()
    assert page.count("<table>") == 1 and "<strong>missed</strong>" in page
    assert "| loop time (Fig. 1-2) |  | 1 | < 2 | ms | met |  |" in report  # shown with all

    # the rebuilt report derives the table again and lists it once
    pd.DataFrame({"x": [0.0, 1.0]}).to_parquet(folder / "values.parquet")
    assert main(["report", str(folder), "--quiet"]) == 0
    rebuilt = pd.read_parquet(folder / f"{TARGETS_TABLE}.parquet")
    assert rebuilt.status.tolist() == ["met"] and rebuilt.reason.tolist() == [""]
    manifest = (folder / "manifest.json").read_text()
    assert manifest.count(f'"{TARGETS_TABLE}"') == 1


# ----------------------------------------------------------------------------- figures


def _inside_canvas(fig, artists) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    for artist in artists:
        box = artist.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1, artist
        assert box.x1 <= canvas.x1 + 1 and box.y1 <= canvas.y1 + 1, artist


def _overlap(fig, a, b) -> bool:
    renderer = fig.canvas.get_renderer()
    return a.get_window_extent(renderer).overlaps(b.get_window_extent(renderer))


def test_angle_panels_have_one_figure_legend_clear_of_the_titles():
    fig, axes = panel_grid(6)
    for ax in axes:
        ax.plot([0, 1], [0, 1], label="desired")
        ax.plot([0, 1], [1, 0], label="1 x K*")
        ax.set_title("index MCP flexion")
    sink = FigureSink()
    finish_angle_panels(sink, fig, axes, "grasp/neutral, sequential", "traces")
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in axes)
    legend = fig.legends[0]
    _inside_canvas(fig, [legend, fig._suptitle, fig._supxlabel, fig._supylabel])
    assert not _overlap(fig, legend, fig._suptitle) and not _overlap(fig, legend, fig._supxlabel)
    plt.close(fig)


def test_movement_figures_label_dofs_colour_by_dof_and_stay_inside_the_canvas():
    from experiments.kinds.movement_cmes.figures import (
        deviation_boxplots,
        heatmap_figure,
        stiffness_figure,
    )

    tables = _movement_tables()
    sink = FigureSink()
    deviation_boxplots(tables["tracking"], sink)
    box = sink.figures["deviation_boxplots"]
    ax = box.axes[0]
    _inside_canvas(box, [ax.yaxis.label, ax.xaxis.label, *ax.get_xticklabels()])

    labels = dof_labels("myohand_r")
    stiffness_figure(sink, tables["stiffness"], labels)
    scatter = sink.figures["stiffness_coactivation"]
    panels = [a for a in scatter.axes if a.get_visible()]
    assert len(panels) == 2 and len(scatter.legends) == 1
    for panel in panels:  # one colour per cDOF, not one per level
        drawn = [c for c in panel.collections if c.get_offsets().size]
        colours = {tuple(c.get_facecolor()[0][:3]) for c in drawn}
        assert len(colours) == 2
    legend_text = [t.get_text() for t in scatter.legends[0].get_texts()]
    assert legend_text == ["wrist flexion", "thumb CMC flexion"]
    _inside_canvas(scatter, [scatter.legends[0], scatter._supylabel, scatter._suptitle])

    cmes = pd.DataFrame(
        {"time": np.repeat([0.0, 0.01], 2), "movement": "grasp/neutral", "method": "sequential",
         "stiffness": "1", "muscle": ["A", "B"] * 2, "excitation": [0.1, 0.2, 0.3, 0.4]}
    )  # fmt: skip
    heatmap_figure(_grasp_config(), {**tables, "cmes": cmes}, sink, "sequential")
    title = sink.figures["cme_heatmap_sequential"].axes[0].get_title()
    assert "at 1 x K* only" in title and "any, 1" in title  # says which level it shows
    for fig in sink.figures.values():
        plt.close(fig)


def test_the_report_comments_on_negative_stiffness_and_counts_frames():
    from experiments.kinds.movement_cmes.report import _frames
    from experiments.kinds.movement_cmes.stiffness import _negative_stiffness

    tables = _movement_tables()
    text = _negative_stiffness(tables["stiffness"], dof_labels("myohand_r"))
    lowest = tables["stiffness"].k_measured.min()
    assert "Negative measured stiffness" in text and f"{lowest:.2f} N m/rad" in text
    stats = pd.DataFrame({"method": ["sequential", "ocp"], "status": ["151 optimal", "optimal"]})
    assert _frames(stats).status.tolist() == ["151 frames optimal", "optimal"]
    positive = tables["stiffness"].assign(k_measured=1.0)
    assert "positive in every frame" in _negative_stiffness(positive, {})


def test_static_and_cpg_targets_are_measured_on_small_tables():
    from experiments.kinds.static_postures.report import target_measurements
    from experiments.reporting.cpg import gait_measurements

    config = load_config(resolve_experiment("static_postures.yaml"), [])
    tables = {
        "static_summary": pd.DataFrame(
            {"stiffness": ["any", "2"], "torque_error_p99_pct": [0.1, 0.2],
             "unreachable_postures": [0, 3], "cme_max_pct": [100.0, 90.0],
             "cme_p95_pct": [4.7, 80.0], "cme_median_pct": [0.0, 0.0],
             "posture_mean_cme_median_pct": [2.0, 19.0]}
        ),
        "static_meta": pd.DataFrame({"cme_slope_pct_per_kstar": [6.0], "cme_r": [0.8]}),
        "stiffness_regression": pd.DataFrame(
            {"dof": ["flexion_r", "mcp2_flexion_r", "mcp3_flexion_r"], "r": [0.9, 0.3, 0.5],
             "slope": [0.7, 0.8, 0.9], "coactivation_vs_stiffness_r": [0.4, 0.6, 0.8]}
        ),
    }  # fmt: skip
    table = targets_table(
        registry.kind_targets("static_postures"), target_measurements(config, tables)
    )
    got = dict(zip(table.target, zip(table.measured, table.status, strict=True), strict=True))
    assert got["torque_error_p99"] == (0.2, "missed")
    assert got["cme_max_any"] == (100.0, "missed")
    assert got["cme_median_2k"] == (19.0, "met")
    assert got["cme_slope"] == (6.0, "met")
    assert got["desired_measured_r"][0] == pytest.approx(0.4)  # fingers only: MCP2, MCP3
    assert got["coactivation_stiffness_r"][0] == pytest.approx(0.6)

    u = np.linspace(0.1, 1.5, 8)
    gait = pd.DataFrame(
        {"u": u, "speed": u, "cycle_duration": np.linspace(1.9, 0.6, 8),
         "halbertsma_swing": np.linspace(0.33, 0.2, 8), "stance": np.linspace(1.6, 0.35, 8),
         "multiplier": 0.5, "walking_range": True}
    )  # fmt: skip
    gait["swing"] = gait.halbertsma_swing + 0.01 * np.arange(8)  # off by up to 0.07 s
    gait["halbertsma_stance"] = gait.stance
    cpg = targets_table(
        registry.kind_targets("cpg_fit"), gait_measurements("NLP optimum", gait)
    ).set_index("target")
    assert cpg.loc["r2_stance", "status"] == "met" and cpg.loc["r2_velocity", "status"] == "met"
    assert cpg.loc["r2_swing", "status"] == "missed"
    assert "0.070 s" in cpg.loc["r2_swing", "reason"]  # the largest swing error
    assert math.isclose(cpg.loc["r2_velocity", "measured"], 1.0)


def test_the_bundled_docs_describe_the_targets_block_and_glossary():
    docs = (Path(__file__).parents[1] / "docs" / "experiments.md").read_text()
    assert "seed_targets" in docs and "Glossary" in docs


def test_emg_targets_name_the_floor_of_the_chain_where_missed():
    from experiments.kinds.emg_control.report import target_measurements

    config = load_config(resolve_experiment("emg_control.yaml"), [])
    columns = ["static_median_pct_rom", "dynamic_median_pct_rom", "reconstruction_mean_pct"]
    headline = pd.DataFrame(
        [
            {"selection": "seed", "split": "train", **dict(zip(columns, (8, 25, 12), strict=True))},
            {"selection": "seed", "split": "test", **dict(zip(columns, (11, 30, 14), strict=True))},
        ]
    )
    tables = {
        "decoder": pd.DataFrame({"selection": ["seed"], "n_emg_pcs": [12], "n_cme_pcs": [35]}),
        "loop_timing": pd.DataFrame(
            {
                "key": ["loop_reference", "forward_reference", "decoder"],
                "ms_per_frame_median": [2.5, 2.4, 0.04],
            }
        ),
        "decoder_floor": pd.DataFrame(
            {"case": ["CMEs (no decoding)", "ideal subject"], **dict.fromkeys(columns, [5.0, 7.0])}
        ),
    }
    table = targets_table(
        registry.kind_targets("emg_control"), target_measurements(config, tables, headline)
    )
    status = dict(zip(table.target + "|" + table.case, table.status, strict=True))
    assert status["static_median|SYNTHETIC, seed selection, train"] == "met"
    assert status["static_median|SYNTHETIC, seed selection, test"] == "missed"
    assert status["dynamic_median|SYNTHETIC, seed selection, train"] == "missed"
    assert status["emg_pcs|SYNTHETIC, seed selection"] == "met"
    assert status["cme_pcs|SYNTHETIC, seed selection"] == "missed"  # 35 vs 22 +- 6
    assert status["loop_ms|reference step"] == "missed"
    assert "forward step takes 2.40 ms" in table[table.target == "loop_ms"].reason.iloc[0]
    missed = table[(table.target == "dynamic_median") & (table.status == "missed")]
    assert "CMEs alone 5.0, ideal subject 7.0" in missed.reason.iloc[0]
    assert table.set_index("target").loc["loop_ms", "timing"]  # goes to seed_targets_timing


def test_ocp_solvers_targets_measure_every_run_but_the_reference():
    from experiments.kinds.ocp_solvers.report import target_measurements

    summary = pd.DataFrame(
        {
            "run": ["ipopt", "sqp_hpipm", "ipopt_tol_1e-10"],
            "converged": [7, 6, 7],
            "n": [7, 7, 7],
            "max_abs_objective_rel_diff": [1.5e-2, 1.9e-4, 0.0],
        }
    )
    got = {(m.case, m.target): m.measured for m in target_measurements(summary, "ipopt_tol_1e-10")}
    assert got == {
        ("ipopt", "objective_vs_reference"): 1.5e-2,
        ("ipopt", "converged_fraction"): 1.0,
        ("sqp_hpipm", "objective_vs_reference"): 1.9e-4,
        ("sqp_hpipm", "converged_fraction"): 6 / 7,
    }
    table = targets_table(
        registry.kind_targets("ocp_solvers"), target_measurements(summary, "ipopt_tol_1e-10")
    )
    status = dict(zip(table.case + "|" + table.target, table.status, strict=True))
    assert status == {
        "ipopt|objective_vs_reference": "missed",
        "ipopt|converged_fraction": "met",
        "sqp_hpipm|objective_vs_reference": "missed",
        "sqp_hpipm|converged_fraction": "missed",
    }


def test_a_diagnosis_leaves_out_the_frames_of_failed_solves():
    """A failed frame has no torque error (NaN): the worst cDOF is found among the others,
    and a run whose frames all failed gets no reason rather than an internal error (the
    slow ``test_a_failed_qp_solve_is_counted_with_on_failed_solve_count`` found it)."""
    from experiments.kinds.movement_cmes.report import _p99, _worst_dof

    rows = pd.DataFrame(
        {"dof": ["a", "a", "b", "b"], "error_pct_max_static_torque": [np.nan, 0.2, 0.5, np.nan]}
    )
    reason = _worst_dof(rows, "error_pct_max_static_torque", _p99, {}, ".2f")
    assert reason == "worst cDOF b (0.50%); without it 0.20%"
    rows["error_pct_max_static_torque"] = np.nan
    assert _worst_dof(rows, "error_pct_max_static_torque", _p99, {}, ".2f") == ""
