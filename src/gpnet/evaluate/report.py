"""Evaluation reports: one folder with ``report.md``, ``summary.json``, CSV tables and PNG plots.

Plots (matplotlib, offscreen: figures are drawn with the Agg canvas, never pyplot):

* ``success_coverage.png``: mean success % against mean coverage % as k runs from 1 to
  100 % (the rule-based trade-off curve; k = 10/30/50/100 marked);
* ``outcomes.png``: simulated outcome histogram;
* ``calibration.png``: predicted score (binned by quantile) against the simulated success
  rate of the grasps in each bin.

The folder is written atomically (:func:`gpnet.io.atomic_directory`): a reader sees the
old report or the complete new one.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gpnet.evaluate.benchmark import BenchmarkResult
from gpnet.evaluate.rule import RuleEvaluation
from gpnet.evaluate.simulation import SimEvaluation
from gpnet.io import atomic_directory, atomic_write_text, write_json

#: k levels of the success–coverage curve (percent).
CURVE_K = tuple(range(1, 101))


# ------------------------------------------------------------------ tables
def _fmt(value: Any, digits: int = 1) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, (float, np.floating)):
        return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"
    return str(value)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table; floats with one decimal, NaN/None as ``n/a``."""
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" if i == 0 else "---:" for i in range(len(headers))) + "|"]
    out += ["| " + " | ".join(_fmt(v).replace("|", "\\|") for v in row) + " |" for row in rows]
    return "\n".join(out)


def _csv_text(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(headers)
    writer.writerows([["" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v for v in row]
                      for row in rows])
    return buffer.getvalue()


def _k_headers(prefix: str, ks: Sequence[float]) -> list[str]:
    return [f"{prefix}@{k:g}%" for k in ks]


def rule_tables(rule: RuleEvaluation) -> tuple[list[str], list[list[Any]], list[list[Any]]]:
    """Headers, per-object rows and the one mean row of a rule evaluation."""
    ks = rule.config.top_k_percent
    headers = ["object", "predictions", "positives"] + _k_headers("success", ks) + _k_headers("coverage", ks)
    rows = [[r["label"], r["n_predictions"], r["n_positives"], *r["success"], *r["coverage"]] for r in rule.per_object()]
    mean = [[f"mean over {len(rule.objects)}", sum(o.n_predictions for o in rule.objects),
             sum(o.n_positives for o in rule.objects), *rule.mean_success(), *rule.mean_coverage()]]
    return headers, rows, mean


def sim_tables(sim: SimEvaluation) -> tuple[list[str], list[list[Any]], list[list[Any]]]:
    ks = sim.config.top_k_percent
    names = [name for _, name in sorted(sim.status_names.items())]
    headers = ["object", "predictions", "simulated"] + _k_headers("sim success", ks) + names
    rows = [[r["object_id"], r["n_predictions"], r["n_simulated"], *r["success"], *[r["outcomes"].get(n, 0) for n in names]]
            for r in sim.per_object()]
    totals = sim.outcome_counts()
    mean = [[f"mean over {len(sim.objects)}", sum(o.n_ranked for o in sim.objects),
             sum(o.n_predictions for o in sim.objects), *sim.mean_success(), *[totals.get(n, 0) for n in names]]]
    return headers, rows, mean


def benchmark_tables(bench: BenchmarkResult) -> tuple[list[str], list[list[Any]]]:
    ks = bench.config.rule.top_k_percent
    rows_in = bench.table()
    has_rule = any("success" in r for r in rows_in)
    has_sim = any("sim_success" in r for r in rows_in)
    headers = ["planner", "observations", "grasps/obs", "time/obs (s)", "time per 10k (s)", "warm-up (s)"]
    if has_rule:
        headers += _k_headers("success", ks) + _k_headers("coverage", ks)
    if has_sim:
        headers += _k_headers("sim success", ks)
    rows = []
    for r in rows_in:
        row = [r["planner"], r["observations"], r["mean_grasps"], r["mean_s"], r["seconds_per_10k"], r["warmup_s"]]
        if has_rule:
            row += r.get("success", [None] * len(ks)) + r.get("coverage", [None] * len(ks))
        if has_sim:
            row += r.get("sim_success", [None] * len(ks))
        rows.append(row)
    return headers, rows


# ------------------------------------------------------------------ plots
def _figure(width: float = 6.0, height: float = 4.5):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, format="png")


def plot_success_coverage(path: str | os.PathLike, curves: dict[str, RuleEvaluation],
                          marks: Sequence[float] = (10, 30, 50, 100)) -> None:
    """Mean coverage % (x) against mean success % (y) for k = 1..100 %, one line per curve."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for name, rule in curves.items():
        coverage, success = rule.mean_coverage(CURVE_K), rule.mean_success(CURVE_K)
        ax.plot(coverage, success, label=name)
        mc, ms = rule.mean_coverage(marks), rule.mean_success(marks)
        ax.scatter(mc, ms, s=18)
        for k, x, y in zip(marks, mc, ms):
            if np.isfinite(x) and np.isfinite(y):
                ax.annotate(f"{k:g}%", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("coverage (%)")
    ax.set_ylabel("success (%)")
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 100)
    ax.set_title("Rule-based success vs coverage (top k %, k = 1..100)")
    ax.grid(True, alpha=0.3)
    if curves:
        ax.legend(fontsize=8)
    _save(fig, Path(path))


def plot_outcomes(path: str | os.PathLike, counts: dict[str, dict[str, int]]) -> None:
    """Grouped bars: trials per outcome, one group per evaluation (e.g. per planner)."""
    fig = _figure(7.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    names = list(dict.fromkeys(n for c in counts.values() for n in c))  # the simulator's code order
    width = 0.8 / max(1, len(counts))
    x = np.arange(len(names))
    for i, (series, c) in enumerate(counts.items()):
        ax.bar(x + i * width - 0.4 + width / 2, [c.get(n, 0) for n in names], width, label=series)
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("grasps")
    ax.set_title("Simulated outcomes")
    if counts:
        ax.legend(fontsize=8)
    _save(fig, Path(path))


def calibration_bins(scores: np.ndarray, success: np.ndarray, n_bins: int = 10) -> list[dict]:
    """Quantile bins of ``scores (T,)``: ``{lo, hi, mean_score, success_percent, count}`` each.

    Quantile (not equal-width) bins because planners' scores live on different scales
    (probabilities for GPNet, Ferrari–Canny ε for the baseline).
    """
    scores = np.asarray(scores, dtype=np.float64)
    success = np.asarray(success, dtype=bool)
    if scores.size == 0:
        return []
    edges = np.unique(np.quantile(scores, np.linspace(0.0, 1.0, n_bins + 1)))
    if edges.size == 1:
        edges = np.array([edges[0], edges[0]])
    which = np.clip(np.searchsorted(edges, scores, side="right") - 1, 0, edges.size - 2)
    out = []
    for b in range(edges.size - 1):
        mask = which == b
        if mask.any():
            out.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "mean_score": float(scores[mask].mean()),
                        "success_percent": float(100.0 * success[mask].mean()), "count": int(mask.sum())})
    return out


def plot_calibration(path: str | os.PathLike, series: dict[str, tuple[np.ndarray, np.ndarray]], n_bins: int = 10) -> None:
    """Binned mean predicted score (x) against simulated success % (y), one line per series."""
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    unit_interval = True
    for name, (scores, success) in series.items():
        bins = calibration_bins(scores, success, n_bins)
        if not bins:
            continue
        unit_interval &= bool(np.all((np.asarray(scores) >= 0) & (np.asarray(scores) <= 1)))
        ax.plot([b["mean_score"] for b in bins], [b["success_percent"] for b in bins], marker="o", label=name)
    if unit_interval:
        ax.plot([0, 1], [0, 100], linestyle="--", color="grey", linewidth=0.8, label="calibrated")
    ax.set_xlabel("predicted score (bin mean)")
    ax.set_ylabel("simulated success (%)")
    ax.set_ylim(0, 100)
    ax.set_title("Score calibration")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, Path(path))


# ------------------------------------------------------------------ the report
def write_report(out_dir: str | os.PathLike, *, title: str = "gpnet evaluation",
                 rule: RuleEvaluation | None = None, sim: SimEvaluation | None = None,
                 benchmark: BenchmarkResult | None = None, inputs: dict | None = None,
                 extra=None) -> Path:
    """Write the report folder (see the module docstring); returns the ``report.md`` path.

    ``extra(folder)``, when given, writes more files into the folder before it is renamed
    into place (so they appear, or fail, with the report)."""
    out_dir = Path(out_dir)
    md: list[str] = [f"# {title}", ""]
    summary: dict[str, Any] = {"inputs": inputs or {}}
    if inputs:
        md += ["## Inputs", ""] + [f"- **{k}**: `{v}`" for k, v in inputs.items()] + [""]
    with atomic_directory(out_dir) as tmp:
        if benchmark is not None and benchmark.table1:
            headers, rows = benchmark.table1_rows()
            md += ["## Table 1: time to produce and score 10,000 grasps per object", "",
                   "The seed's figures (from the source document) next to ours on the same views: each planner "
                   f"was asked for {benchmark.config.n_grasps:,} grasps per observation and timed after a warm-up "
                   "call that is not counted (wall-clock seconds, scaled to 10,000 grasps; torch on "
                   f"{benchmark.cpu_threads or 'its default number of'} CPU thread(s); the antipodal baseline is "
                   "NumPy on the CPU). success@k and coverage@k: rule-based, against the ground truth, top k % "
                   f"by rule `{benchmark.config.rule.top_k_rule}`; means over observations.", "",
                   markdown_table(headers, rows), ""]
            if not benchmark.gpu_runs:
                md += ["No GPU was available: the GPU column is n/a.", ""]
            atomic_write_text(tmp / "table1.csv", _csv_text(headers, rows))
        if benchmark is not None:
            headers, rows = benchmark_tables(benchmark)
            md += ["## Planners (same objects and views)", "",
                   f"Each planner was asked for {benchmark.config.n_grasps} grasps per observation; "
                   "times are wall-clock seconds per observation after the first (warm-up) call.", "",
                   markdown_table(headers, rows), ""]
            atomic_write_text(tmp / "planners.csv", _csv_text(headers, rows))
            summary["benchmark"] = benchmark.summary()
            curves = {r.name: r.rule for r in benchmark.runs if r.rule is not None}
            if curves:
                plot_success_coverage(tmp / "success_coverage.png", curves, benchmark.config.rule.top_k_percent)
                md += ["![success vs coverage](success_coverage.png)", ""]
            sims = {r.name: r.sim for r in benchmark.runs if r.sim is not None}
            if sims:
                plot_outcomes(tmp / "outcomes.png", {n: s.outcome_counts() for n, s in sims.items()})
                plot_calibration(tmp / "calibration.png", {n: s.scored_outcomes() for n, s in sims.items()})
                md += ["![outcomes](outcomes.png)", "", "![calibration](calibration.png)", ""]
        if rule is not None:
            md += _rule_section(rule)
            headers, rows, mean = rule_tables(rule)
            atomic_write_text(tmp / "rule_per_object.csv", _csv_text(headers, rows + mean))
            plot_success_coverage(tmp / "success_coverage.png", {"predictions": rule}, rule.config.top_k_percent)
            md += ["![success vs coverage](success_coverage.png)", ""]
            summary["rule"] = rule.summary()
        if sim is not None:
            md += _sim_section(sim)
            headers, rows, mean = sim_tables(sim)
            atomic_write_text(tmp / "sim_per_object.csv", _csv_text(headers, rows + mean))
            plot_outcomes(tmp / "outcomes.png", {sim.config.protocol: sim.outcome_counts()})
            scores, success = sim.scored_outcomes()
            plot_calibration(tmp / "calibration.png", {"predictions": (scores, success)})
            bins = calibration_bins(scores, success)
            md += ["![outcomes](outcomes.png)", "", "![calibration](calibration.png)", ""]
            if bins:
                md += ["### Score calibration", "",
                       markdown_table(["score range", "grasps", "mean score", "sim success %"],
                                      [[f"{b['lo']:.3g} – {b['hi']:.3g}", b["count"], f"{b['mean_score']:.3g}",
                                        b["success_percent"]] for b in bins]), ""]
            else:
                md += ["No simulated grasp carries a score, so there is no calibration table.", ""]
            summary["sim"] = sim.summary()
            summary["sim"]["calibration"] = bins
        atomic_write_text(tmp / "report.md", "\n".join(md) + "\n")
        write_json(tmp / "summary.json", summary)
        if extra is not None:
            extra(tmp)
    return out_dir / "report.md"


def _listed(title: str, labels: list[str], meaning: str) -> list[str]:
    if not labels:
        return []
    shown = ", ".join(f"`{x}`" for x in labels[:50]) + (f" and {len(labels) - 50} more" if len(labels) > 50 else "")
    return [f"**{title}** ({len(labels)}; {meaning}): {shown}", ""]


def _rule_section(rule: RuleEvaluation) -> list[str]:
    cfg = rule.config
    headers, rows, mean = rule_tables(rule)
    return ["## Rule-based evaluation", "",
            f"A prediction matches a ground-truth positive if centres are within {cfg.centre_threshold:g} m and "
            f"orientations within {cfg.angle_threshold_deg:g}° ({'symmetry-aware' if cfg.symmetric else 'no symmetry'}). "
            "success@k = share of the top-k % predictions matching a positive; coverage@k = share of positives "
            f"matched by a top-k % prediction (top-k rule `{cfg.top_k_rule}`); means over objects.", "",
            markdown_table(headers, mean), "",
            *_listed("Objects without predictions", rule.missing_predictions, "counted as 0"),
            *_listed("Objects without positives", rule.without_positives, "coverage undefined, left out of its mean"),
            "### Per object", "", markdown_table(headers, rows), ""]


def _sim_section(sim: SimEvaluation) -> list[str]:
    headers, rows, mean = sim_tables(sim)
    cut = sim.config.max_grasps_per_object
    note = f" Only the top {cut} predictions per object were ranked and simulated." if cut else ""
    return [f"## Simulation-based evaluation ({sim.config.protocol} protocol)", "",
            f"Engine `{sim.config.engine}`. sim success@k = share of the top-k % predictions whose simulated outcome "
            f"is success (top-k rule `{sim.config.top_k_rule}`); means over objects.{note}", "",
            markdown_table(headers, mean), "",
            *_listed("Objects without predictions", sim.missing_predictions, "counted as 0"),
            "### Per object", "", markdown_table(headers, rows), ""]
