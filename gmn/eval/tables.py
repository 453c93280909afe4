"""The paper's result tables (II–V) across runs, from ``test_results.json`` files: loading, row
identity, Markdown, CSV. One run's own tables (``test_results.md`` / ``.csv``) are ``run_results.py``.

A *run* is one ``test_results.json`` written by ``gmn test`` (see ``gmn.eval.evaluate.run_test``).
Which table row a run fills is read from its ``model_config``, never from its folder name: the
switches of the paper's tables (``IDENTITY``) are compared with the full model's defaults, and the
set of differing switches names the row (``ROWS``; e.g. ``{"temporal_scan": False}`` is "LS + GS",
Table IV row 3 / Table III "Ours w/o TS"). Size fields (d, T, layers, ...) do not name a row; a run
whose switches match no paper row is still reported, under "Other runs", labelled by its switches.

Cells are "mean ± std" over the repeated evaluation runs recorded in the file (paper: three runs).
A row with no run, or a bucket with no episode, is "–": a number is never made up.
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Iterable, Sequence

from gmn.eval import paper
from gmn.eval.metrics import BUCKETS, mean_std
from gmn.eval.run_results import METHOD_LABELS, RESULTS_FILE, format_mean_std
from gmn.models.config import ModelConfig

BASELINE_ROWS = ("random", "rule", "oracle")

# ModelConfig switches that name a row of the paper's tables (Tables I, II, IV, V).
IDENTITY = ("graph", "local_scan", "global_scan", "temporal_scan", "edge_prior", "ordering", "top_k", "prior",
            "prior_noise", "temporal_order", "sequence_model")
_DEFAULTS = {f.name: f.default for f in fields(ModelConfig)}


class RunError(ValueError):
    """A run directory or results file that cannot be read (missing, partial, corrupt)."""


@dataclass(frozen=True)
class Row:
    key: str
    label: str
    switches: tuple[tuple[str, Any], ...]  # the identity switches that differ from the full model


def _row(key: str, label: str, **switches: Any) -> Row:
    return Row(key, label, tuple(sorted(switches.items())))


# Every row the shipped configs (configs/ablations/*.yaml) produce, in table order.
ROWS: dict[str, Row] = {r.key: r for r in (
    _row("baseline", "Baseline (no graph: V + action)", graph=False),
    _row("ls", "LS", global_scan=False, temporal_scan=False),
    _row("ls_gs", "LS + GS (Ours w/o TS)", temporal_scan=False),
    _row("full", "Graph-MambaNav (LS + GS + TS)"),
    _row("fr_edges", "Ours w/ F-R LS edges", edge_prior="random_fixed"),
    _row("lr_edges", "Ours w/ L-R LS edges", edge_prior="random_learnable"),
    _row("fllm_edges", "Ours w/ F-LLM LS edges", edge_prior="llm_fixed"),
    _row("ro_gs", "Ours w/ RO GS", ordering="random"),
    _row("cp_ts", "Ours w/ C-P TS", temporal_order="reversed"),
    _row("degree_gs", "Ours w/ degree-order GS (Graph-Mamba)", ordering="degree"),
    _row("top5", "Top-5 ordered nodes", top_k=5),
    _row("top10", "Top-10 ordered nodes", top_k=10),
    _row("top15", "Top-15 ordered nodes", top_k=15),
    _row("top20", "Top-20 ordered nodes", top_k=20),
    _row("noise10", "All + 10% noisy relations", prior_noise=0.1),
    _row("noise20", "All + 20% noisy relations", prior_noise=0.2),
    _row("noise30", "All + 30% noisy relations", prior_noise=0.3),
    _row("transformer", "Transformer variant", sequence_model="transformer"),
)}
_BY_SWITCHES = {r.switches: r for r in ROWS.values()}


def signature(model_config: dict, num_nodes: int | None = None) -> tuple[tuple[str, Any], ...]:
    """The identity switches of ``model_config`` that differ from the full model, normalised.

    Normalisation removes switches that have no effect: without the graph nothing else matters;
    ``top_k >= N`` orders all nodes (= None); without the temporal scan its direction is moot;
    without the global scan its order is moot.
    """
    cfg = {k: model_config.get(k, _DEFAULTS[k]) for k in IDENTITY}
    if not cfg["graph"]:
        return (("graph", False),)
    if cfg["top_k"] is not None and num_nodes is not None and cfg["top_k"] >= num_nodes:
        cfg["top_k"] = None
    if not cfg["temporal_scan"]:
        cfg["temporal_order"] = _DEFAULTS["temporal_order"]
    if not cfg["global_scan"]:
        cfg["ordering"], cfg["top_k"] = _DEFAULTS["ordering"], _DEFAULTS["top_k"]
    if isinstance(cfg["prior_noise"], float):
        cfg["prior_noise"] = round(cfg["prior_noise"], 6)
    return tuple(sorted((k, v) for k, v in cfg.items() if v != _DEFAULTS[k]))


def row_of(model_config: dict, num_nodes: int | None = None) -> Row:
    """The paper row a model config fills, or an ad-hoc row labelled by its switches."""
    sig = signature(model_config, num_nodes)
    if sig in _BY_SWITCHES:
        return _BY_SWITCHES[sig]
    label = "Ours w/ " + ", ".join(f"{k}={v}" for k, v in sig)
    return Row("other:" + ",".join(f"{k}={v}" for k, v in sig), label, sig)


# --------------------------------------------------------------------------- loading runs

@dataclass
class Run:
    """One ``test_results.json`` and what the report needs from it."""

    path: Path  # the results file
    results: dict
    model_config: dict
    row: Row
    benchmark: str  # data_dir (normalised) + vocabulary: the columns that may be compared
    mtime: float = 0.0
    num_nodes: int | None = None

    @property
    def dir(self) -> Path:
        return self.path.parent

    @property
    def memory_length(self) -> int:
        return int(self.model_config.get("memory_length", _DEFAULTS["memory_length"]))


def _need(d: Any, keys: Sequence[str], where: str, path: Path) -> Any:
    cur = d
    for i, k in enumerate(keys):
        if not isinstance(cur, dict) or k not in cur:
            got = sorted(cur)[:8] if isinstance(cur, dict) else type(cur).__name__
            raise RunError(f"{path}: missing {where} key {'.'.join(keys[:i + 1])!r} (found {got}); the file is partial "
                           f"or not written by `gmn test` — rerun `gmn test --ckpt_path <checkpoint>`")
        cur = cur[k]
    return cur


def load_run(path: str | os.PathLike) -> Run:
    """Read and validate one results file (or a run folder holding exactly one ``test_results.json``)."""
    p = Path(path)
    if p.is_dir():
        found = sorted(p.rglob(RESULTS_FILE))
        if not found:
            raise RunError(f"{p}: no {RESULTS_FILE} in this folder or below; evaluate the run first with "
                           f"`gmn test --config <config> --ckpt_path <checkpoint>`")
        if len(found) > 1:
            raise RunError(f"{p}: {len(found)} {RESULTS_FILE} files below; pass them one by one or as a glob")
        p = found[0]
    if not p.is_file():
        raise RunError(f"{p}: no such run folder or {RESULTS_FILE}")
    try:
        results = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise RunError(f"{p}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno}); the file is truncated or "
                       f"corrupt — rerun `gmn test`") from None
    except (OSError, UnicodeDecodeError) as e:
        raise RunError(f"{p}: cannot read ({e})") from None
    if not isinstance(results, dict):
        raise RunError(f"{p}: expected a JSON object written by `gmn test`, got {type(results).__name__}")
    if results.get("split", "test") != "test":
        raise RunError(f"{p}: results of the {results.get('split')!r} split; the paper's tables report the test split "
                       f"(`gmn test` without `--model.evaluation.split val`)")
    mc = results.get("model_config")
    if not isinstance(mc, dict):
        raise RunError(f"{p}: no 'model_config' (the table row is read from it); rerun `gmn test` with this gmn")
    for method in [m for m in METHOD_LABELS if m in ("ours", "random") or m in results]:
        overall = _need(results, (method, "overall"), "results", p)
        for b in BUCKETS:
            cell = _need(overall, (b,), f"{method}.overall", p)
            for m in ("SR", "SPL"):
                v = _need(cell, (m, "mean"), f"{method}.overall.{b}", p)
                if v is not None and not isinstance(v, (int, float)):
                    raise RunError(f"{p}: {method}.overall.{b}.{m}.mean must be a number or null, got {v!r}")
    num_nodes = None
    try:
        from gmn.data.vocabulary import load_vocabulary

        num_nodes = len(load_vocabulary(mc.get("vocabulary", "ai2thor")))
    except (ValueError, OSError):
        pass  # an unknown vocabulary still gets a row; only top_k >= N normalisation needs N
    data_dir = str(results.get("data_dir") or "?")
    benchmark = f"{os.path.normpath(data_dir)} ({mc.get('vocabulary', '?')})"
    return Run(path=p, results=results, model_config=mc, row=row_of(mc, num_nodes), benchmark=benchmark,
               mtime=p.stat().st_mtime, num_nodes=num_nodes)


def find_runs(patterns: Iterable[str]) -> tuple[list[Path], list[str]]:
    """Expand run folders, results files and globs into results-file paths; plus messages for misses.

    A folder stands for every ``test_results.json`` at or below it (a Lightning root holds one per
    ``version_k``); a glob may match folders or files.
    """
    import glob

    paths: list[Path] = []
    errors: list[str] = []
    for pat in patterns:
        matches = sorted(glob.glob(pat, recursive=True)) if glob.has_magic(pat) else [pat]
        if not matches:
            errors.append(f"{pat}: the glob matches nothing")
            continue
        for m in matches:
            p = Path(m)
            if p.is_dir():
                found = sorted(p.rglob(RESULTS_FILE))
                if found:
                    paths.extend(found)
                elif glob.has_magic(pat) and not any(p.iterdir()):
                    continue  # an empty folder a glob happened to match
                else:
                    errors.append(f"{p}: no {RESULTS_FILE} in this folder or below; evaluate the run first with "
                                  f"`gmn test --config <config> --ckpt_path <checkpoint>`")
            elif p.is_file():
                paths.append(p)
            else:
                errors.append(f"{p}: no such run folder or {RESULTS_FILE}")
    unique = list(dict.fromkeys(p.resolve() for p in paths))
    return unique, errors


def load_runs(patterns: Iterable[str]) -> tuple[list[Run], list[str]]:
    """Every readable run, and one clear message per unreadable one (never a traceback)."""
    paths, errors = find_runs(patterns)
    runs = []
    for p in paths:
        try:
            runs.append(load_run(p))
        except RunError as e:
            errors.append(str(e))
    return runs, errors


# --------------------------------------------------------------------------- cells

@dataclass
class Cell:
    """mean ± std of one metric, over the evaluation runs of one run or over several pooled runs."""

    mean: float | None
    std: float | None
    n: int = 0  # episodes behind the number
    runs: int = 0  # training runs pooled

    def fmt(self, digits: int = 2) -> str:
        return format_mean_std(self.mean, self.std, digits)


MISSING = Cell(None, None)


def metric_cell(runs: Sequence[Run], method: str, bucket: str, metric: str, group: str = "overall",
                key: str | None = None) -> Cell:
    """One table cell. One run: its own mean ± std over evaluation runs. Several runs filling the
    same row (training seeds): mean ± std over the runs' means (decision: seeds are the replicates)."""
    vals, ns = [], []
    for r in runs:
        node = r.results.get(method, {}).get(group, {})
        node = node.get(key, {}) if key is not None else node
        c = node.get(bucket)
        if not c or c.get(metric, {}).get("mean") is None:
            continue
        vals.append((float(c[metric]["mean"]), c[metric].get("std")))
        ns.append(int(c.get("n", 0)))
    if not vals:
        return MISSING
    if len(vals) == 1:
        m, s = vals[0]
        return Cell(m, None if s is None else float(s), ns[0], 1)
    m, s = mean_std([v for v, _ in vals])
    return Cell(m, s, sum(ns), len(vals))


# --------------------------------------------------------------------------- assembling tables

@dataclass
class Table:
    """A titled Markdown table; ``records`` are its numbers for the CSV (one per cell)."""

    name: str
    title: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    records: list[dict] = field(default_factory=list)

    def markdown(self) -> str:
        out = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |", "|" + "---|" * len(self.header)]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        out += [""] + [f"{n}" for n in self.notes]
        return "\n".join(out).rstrip() + "\n"


def select_runs(runs: Sequence[Run], memory_length: int | None = None) -> tuple[dict, list[str]]:
    """{benchmark: {row key: [runs]}} for the tables, and notes on runs left out.

    Runs of one row pool only when their model configs agree outside the identity switches (size,
    T, ...); otherwise the most recent group is used and the others are named in a note. With
    ``memory_length`` only runs of that T fill the tables (a T sweep still feeds Fig. 4).
    """
    notes: list[str] = []
    grouped: dict[str, dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        if memory_length is not None and r.memory_length != memory_length:
            continue
        grouped[r.benchmark][r.row.key].append(r)
    out: dict[str, dict[str, list[Run]]] = {}
    for bench, rows in grouped.items():
        out[bench] = {}
        for key, rs in rows.items():
            by_rest: dict[str, list[Run]] = defaultdict(list)
            for r in rs:
                rest = {k: v for k, v in r.model_config.items() if k not in IDENTITY and k != "prior_noise_seed"}
                by_rest[json.dumps(rest, sort_keys=True, default=str)].append(r)
            groups = sorted(by_rest.values(), key=lambda g: max(r.mtime for r in g))
            chosen = groups[-1]
            for g in groups[:-1]:
                notes.append(f"- {ROWS[key].label if key in ROWS else key} on {bench}: left out "
                             f"{', '.join(str(r.dir) for r in g)} (model size/T differ from the newer "
                             f"{chosen[0].dir}; pass --memory_length to choose T)")
            out[bench][key] = chosen
    return out, notes


def _short(bench: str) -> str:
    path, _, vocab = bench.rpartition(" (")
    return f"{Path(path).name} ({vocab}"


def _record(table: str, bench: str, row: str, label: str, method: str, bucket: str, metric: str, c: Cell,
            runs: Sequence[Run]) -> dict:
    return {"table": table, "benchmark": bench, "row": row, "label": label, "method": method, "bucket": bucket,
            "metric": metric, "mean": c.mean, "std": c.std, "n": c.n, "runs": ";".join(relative_path(r.dir) for r in runs)}


def relative_path(path: Path) -> str:
    """A run folder relative to the working directory where it lies below it (a committed report
    must not name the machine's absolute paths), else as it is."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _method_rows(rows: dict[str, list[Run]]) -> list[tuple[str, str, str, list[Run]]]:
    """(row key, label, method in the JSON, runs) for Tables II/III: the baselines (random, rule,
    oracle), then our variants.

    The baselines are evaluated inside every run on that run's episodes; the table takes them from
    the full model's run (else any run of the benchmark), so they saw the same episodes.
    """
    any_runs = rows.get("full") or next(iter(rows.values()), [])
    out = [(m, METHOD_LABELS[m], m, any_runs[:1]) for m in BASELINE_ROWS]
    for key in ("baseline", "transformer", "ls_gs", "full"):
        out.append((key, ROWS[key].label, "ours", rows.get(key, [])))
    return out


def table_comparison(selected: dict) -> Table:
    """Paper Table II: ALL and L≥5, SR and SPL, one column group per benchmark."""
    benches = sorted(selected)
    header = ["Method"] + [f"{_short(b)} {col}" for b in benches
                           for col in ("SR ALL (%)", "SPL ALL (%)", "SR L≥5 (%)", "SPL L≥5 (%)")]
    header.append("Paper, AI2-THOR (SR / SPL ALL, SR / SPL L≥5)")
    t = Table("table2_comparison", "Table II — comparison (SR / SPL, mean ± std: over seeds where a row has several training runs, else over its evaluation runs)", header, [])
    keys = [(m, METHOD_LABELS[m]) for m in BASELINE_ROWS] + [(k, ROWS[k].label) for k in ("baseline", "transformer", "ls_gs", "full")]
    for key, label in keys:
        line = [label]
        for b in benches:
            mrows = {k: (m, rs) for k, _, m, rs in _method_rows(selected[b])}
            method, rs = mrows[key]
            for bucket, metric in (("ALL", "SR"), ("ALL", "SPL"), ("L>=5", "SR"), ("L>=5", "SPL")):
                c = metric_cell(rs, method, bucket, metric) if rs else MISSING
                line.append(c.fmt())
                t.records.append(_record(t.name, b, key, label, method, bucket, metric, c, rs))
        p = paper.TABLE2.get(key)
        line.append("–" if p is None else f"{p[0]:.2f} / {p[1]:.2f}, {p[2]:.2f} / {p[3]:.2f}")
        t.rows.append(line)
    t.notes.append("Paper: the paper's Table II on AI2-THOR (its Baseline row is [Zhu 2017]; it reports no SR for the "
                   "Transformer variant, only its speed in Table I). ")
    t.notes.append("Baseline is this project's no-graph variant (Table IV row 1), the paper's Baseline row "
                   "[Zhu 2017] in spirit. Random (uniform actions), Rule agent (reads only the target's "
                   "detection: turn, centre, walk, Done) and Shortest-path oracle (the offline graph's "
                   "expert: SPL 100 by construction) played the same episodes, in the full model's run.")
    return t


def table_path_length(selected: dict, bench: str) -> Table:
    """Paper Table III: SR and SPL at L≥10 / L≥15 / L≥20."""
    buckets = ("L>=10", "L>=15", "L>=20")
    header = ["Method"] + [f"SR {b.replace('>=', '≥')} (%)" for b in buckets] + [f"SPL {b.replace('>=', '≥')} (%)" for b in buckets]
    t = Table("table3_path_length", f"Table III — path-length buckets, {_short(bench)}", header, [])
    for key, label, method, rs in _method_rows(selected[bench]):
        line = [label]
        for metric in ("SR", "SPL"):
            for b in buckets:
                c = metric_cell(rs, method, b, metric) if rs else MISSING
                line.append(c.fmt())
                t.records.append(_record(t.name, bench, key, label, method, b, metric, c, rs))
        t.rows.append(line)
    n = {b: metric_cell(selected[bench].get("full", []), "ours", b, "SR").n for b in buckets}
    if any(n.values()):
        t.notes.append("Episodes per bucket (full model): " + ", ".join(f"{b.replace('>=', '≥')}: {v}" for b, v in n.items()))
    return t


def _two(rs: Sequence[Run], metric: str, table: str, bench: str, key: str, label: str, records: list) -> str:
    cells = []
    for b in ("ALL", "L>=5"):
        c = metric_cell(rs, "ours", b, metric) if rs else MISSING
        records.append(_record(table, bench, key, label, "ours", b, metric, c, rs))
        cells.append(c.fmt())
    return " / ".join(cells)


def table_ablation(selected: dict, bench: str) -> Table:
    """Paper Table IV: Group I (LS / GS / TS) and Group II (edge priors, orders), ALL / L≥5."""
    rows = selected[bench]
    t = Table("table4_ablation", f"Table IV — ablations, {_short(bench)} (ALL / L≥5)",
              ["ID", "Group", "LS", "GS", "TS", "Method", "SR ALL / L≥5 (%)", "SPL ALL / L≥5 (%)",
               "Paper SR ALL / L≥5 (%)"], [])
    ck = {True: "✓", False: ""}
    group1 = [("1", "baseline", (False, False, False)), ("2", "ls", (True, False, False)),
              ("3", "ls_gs", (True, True, False)), ("4", "full", (True, True, True))]
    for i, key, (ls, gs, ts) in group1:
        rs, label = rows.get(key, []), ROWS[key].label
        t.rows.append([i, "I", ck[ls], ck[gs], ck[ts], label, _two(rs, "SR", t.name, bench, key, label, t.records),
                       _two(rs, "SPL", t.name, bench, key, label, t.records), _paper4(key)])
    group2 = [("5", "fr_edges"), ("6", "lr_edges"), ("7", "fllm_edges"), ("8", "ro_gs"), ("9", "cp_ts"),
              ("10", "full"), ("+", "degree_gs")]
    for i, key in group2:
        rs, label = rows.get(key, []), ROWS[key].label
        t.rows.append([i, "II", "", "", "", label if key != "full" else "Ours (full)",
                       _two(rs, "SR", t.name, bench, key, label, t.records),
                       _two(rs, "SPL", t.name, bench, key, label, t.records), _paper4(key)])
    t.notes.append("Cells: mean ± std over seeds (one value per training run) when a row has several runs.")
    t.notes.append("Row + (degree order, Graph-Mamba's heuristic) is not in the paper; configs/ablations/degree_order.yaml.")
    return t


def _paper4(key: str) -> str:
    p = paper.TABLE4.get(key)
    return "–" if p is None else f"{p[0]:.2f} / {p[1]:.2f}"


def table_ordering_noise(selected: dict, bench: str, num_nodes: int | None) -> Table:
    """Paper Table V: top-k ordered nodes and noisy priors, SR / SPL on ALL."""
    rows = selected[bench]
    t = Table("table5_ordering_noise", f"Table V — ordering and prior noise, {_short(bench)} (ALL)",
              ["Setting", "SR (%)", "SPL (%)", "Paper SR (%)", "Paper SPL (%)"], [])
    all_label = f"All-{num_nodes} ordered nodes" if num_nodes else "All ordered nodes"
    for key in ("top5", "top10", "top15", "top20", "full", "noise10", "noise20", "noise30"):
        rs = rows.get(key, [])
        label = all_label if key == "full" else ROWS[key].label.replace("All +", f"All-{num_nodes} +" if num_nodes else "All +")
        if key.startswith("top") and num_nodes is not None and int(key[3:]) >= num_nodes:
            label += f" (= all {num_nodes}: see the All row)"
            rs = []
        line = [label]
        for metric in ("SR", "SPL"):
            c = metric_cell(rs, "ours", "ALL", metric) if rs else MISSING
            t.records.append(_record(t.name, bench, key, label, "ours", "ALL", metric, c, rs))
            line.append(c.fmt())
        p = paper.TABLE5.get(key)
        line += ["–", "–"] if p is None else [f"{p[0]:.2f} ± {p[1]:.2f}", f"{p[2]:.2f} ± {p[3]:.2f}"]
        t.rows.append(line)
    return t


def table_other(selected: dict) -> Table | None:
    """Runs whose switches match no paper row (e.g. the co-occurrence prior): reported, not dropped."""
    t = Table("other_runs", "Other runs (switches that match no paper row)",
              ["Benchmark", "Method", "SR ALL (%)", "SPL ALL (%)", "SR L≥5 (%)", "SPL L≥5 (%)"], [])
    for bench in sorted(selected):
        for key, rs in sorted(selected[bench].items()):
            if key in ROWS:
                continue
            line = [_short(bench), rs[0].row.label]
            for bucket, metric in (("ALL", "SR"), ("ALL", "SPL"), ("L>=5", "SR"), ("L>=5", "SPL")):
                c = metric_cell(rs, "ours", bucket, metric)
                t.records.append(_record(t.name, bench, key, rs[0].row.label, "ours", bucket, metric, c, rs))
                line.append(c.fmt())
            t.rows.append(line)
    return t if t.rows else None


def table_sources(selected: dict) -> Table:
    """Which results file filled which row, with its evaluation settings and its own SR (so nothing
    is unattributed, and a row's seeds can be read one by one)."""
    t = Table("sources", "Sources", ["Benchmark", "Row", "Run", "T", "d", "episodes × runs", "greedy",
                                     "SR ALL / L≥5 (%, mean)", "greedy SR ALL / L≥5 (%)", "checkpoint"], [])
    for bench in sorted(selected):
        for key, rs in selected[bench].items():
            for r in rs:
                res = r.results
                sr = [" / ".join(format_mean_std(metric_cell([r], m, b, "SR").mean, None, 1) for b in ("ALL", "L>=5"))
                      for m in ("ours", "ours_greedy")]  # means over the file's evaluation runs
                t.rows.append([_short(bench), r.row.label, relative_path(r.path), str(r.memory_length),
                               str(r.model_config.get("d_model", "?")), f"{res.get('episodes', '?')} × {res.get('runs', '?')}",
                               str(res.get("greedy", "?")), *sr, str(res.get("checkpoint") or "–")])
    return t


def build_tables(runs: Sequence[Run], memory_length: int | None = None) -> tuple[list[Table], list[str]]:
    """All comparison tables for these runs, and notes (runs left out of a row)."""
    selected, notes = select_runs(runs, memory_length)
    if not selected:
        return [], notes
    tables = [table_comparison(selected)]
    for bench in sorted(selected):
        nn = next((r.num_nodes for rs in selected[bench].values() for r in rs), None)
        tables += [table_path_length(selected, bench), table_ablation(selected, bench),
                   table_ordering_noise(selected, bench, nn)]
    other = table_other(selected)
    if other is not None:
        tables.append(other)
    tables.append(table_sources(selected))
    return tables, notes


CSV_FIELDS = ["table", "benchmark", "row", "label", "method", "bucket", "metric", "mean", "std", "n", "runs"]
