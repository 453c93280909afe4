"""gmn report: rows from model_config, the right numbers in Markdown and CSV, clear errors on bad runs."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest
import yaml

from gmn.eval.report import report
from gmn.eval.run_results import run_markdown
from gmn.eval.tables import ROWS, RunError, load_run, row_of

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

EXPECTED_ROWS = {
    "table4_1_baseline": "baseline", "table4_2_ls": "ls", "table4_3_ls_gs": "ls_gs", "table4_4_full": "full",
    "table4_5_fixed_random_edges": "fr_edges", "table4_6_learnable_random_edges": "lr_edges",
    "table4_7_fixed_llm_edges": "fllm_edges", "table4_8_random_order": "ro_gs", "table4_9_current_to_past": "cp_ts",
    "degree_order": "degree_gs", "table5_top5": "top5", "table5_top10": "top10", "table5_top15": "top15",
    "table5_top20": "top20", "table5_noise10": "noise10", "table5_noise20": "noise20", "table5_noise30": "noise30",
    "table1_transformer": "transformer", "fig4_T4": "full", "fig4_T16": "full",  # T is not a row switch
}


def cell(results: dict, method: str, bucket: str, metric: str) -> str:
    c = results[method]["overall"][bucket][metric]
    return "–" if c["mean"] is None else f"{c['mean']:.2f} ± {c['std']:.2f}"


def test_every_shipped_ablation_config_names_its_row():
    base = yaml.safe_load((CONFIGS / "ai2thor.yaml").read_text())["model"]["config"]
    for path in sorted((CONFIGS / "ablations").glob("*.yaml")):
        delta = yaml.safe_load(path.read_text())["model"]["config"]
        assert row_of({**base, **delta}, num_nodes=22).key == EXPECTED_ROWS[path.stem], path.name
    assert row_of(base).key == "full"
    # top_k >= N orders every node: it is the full model; an unknown combination gets its own label
    assert row_of({**base, "top_k": 22}, num_nodes=22).key == "full"
    other = row_of({**base, "prior": "cooccurrence"})
    assert other.key not in ROWS and "prior=cooccurrence" in other.label


def test_report_from_two_real_runs(two_runs, tmp_path):
    full = json.loads((two_runs["full"] / "test_results.json").read_text())
    ls_gs = json.loads((two_runs["ls_gs"] / "test_results.json").read_text())
    out = report([str(two_runs["full"]), str(two_runs["ls_gs"])], out=str(tmp_path / "rep"))
    assert out["runs"] == 2 and out["skipped"] == []
    md = Path(out["tables"]).read_text()
    lines = md.splitlines()
    row4 = next(line for line in lines if line.startswith("| 4 | I |"))
    row3 = next(line for line in lines if line.startswith("| 3 | I |"))
    assert f"| {cell(full, 'ours', 'ALL', 'SR')} / {cell(full, 'ours', 'L>=5', 'SR')} |" in row4
    assert f"| {cell(full, 'ours', 'ALL', 'SPL')} / {cell(full, 'ours', 'L>=5', 'SPL')} |" in row4
    assert f"| {cell(ls_gs, 'ours', 'ALL', 'SR')} / {cell(ls_gs, 'ours', 'L>=5', 'SR')} |" in row3
    # rows without a run are "–", never a number
    row1 = next(line for line in lines if line.startswith("| 1 | I |"))
    assert row1.endswith("| – / – | – / – | 63.83 / 52.45 |")  # ours empty; the paper column is the paper's
    random_row = next(line for line in lines if line.startswith("| Random |"))
    assert cell(full, "random", "ALL", "SR") in random_row  # Random from the full model's run
    assert "Table II" in md and "Table III" in md and "Table V" in md and "Sources" in md
    src = next(line for line in lines if "/full/test_results.json" in line)  # its Sources row
    def mean(res: dict, m: str, b: str) -> str:  # a run's own SR, so a row's seeds read one by one
        v = res[m]["overall"][b]["SR"]["mean"]
        return "–" if v is None else f"{v:.1f}"

    assert f"| {mean(full, 'ours', 'ALL')} / {mean(full, 'ours', 'L>=5')} |" in src

    with open(out["csv"]) as f:
        recs = list(csv.DictReader(f))
    got = {(r["table"], r["row"], r["bucket"], r["metric"]): r for r in recs}
    r = got[("table4_ablation", "full", "ALL", "SR")]
    assert float(r["mean"]) == pytest.approx(full["ours"]["overall"]["ALL"]["SR"]["mean"])
    assert int(r["n"]) == full["ours"]["overall"]["ALL"]["n"]
    r = got[("table4_ablation", "ls_gs", "ALL", "SPL")]
    assert float(r["mean"]) == pytest.approx(ls_gs["ours"]["overall"]["ALL"]["SPL"]["mean"])
    assert got[("table4_ablation", "baseline", "ALL", "SR")]["mean"] == ""
    assert any(p.endswith("fig5_sr_vs_relation_variance.png") for p in out["figures"])


def test_report_and_run_tables_show_the_baseline_rows(two_runs, tmp_path):
    full = json.loads((two_runs["full"] / "test_results.json").read_text())
    out = report([str(two_runs["full"]), str(two_runs["ls_gs"])], out=str(tmp_path / "rep"), figures=False)
    lines = Path(out["tables"]).read_text().splitlines()
    for method, label in (("random", "Random"), ("rule", "Rule agent"), ("oracle", "Shortest-path oracle")):
        rows = [line for line in lines if line.startswith(f"| {label} |")]
        assert len(rows) == 2, label  # Table II and Table III
        assert cell(full, method, "ALL", "SR") in rows[0] and cell(full, method, "ALL", "SPL") in rows[0]
    assert any(line.startswith("| Shortest-path oracle | 100.00 ± 0.00 | 100.00 ± 0.00 |") for line in lines)
    with open(out["csv"]) as f:
        recs = {(r["table"], r["row"], r["bucket"], r["metric"]): r for r in csv.DictReader(f)}
    assert float(recs[("table2_comparison", "oracle", "ALL", "SPL")]["mean"]) == 100.0
    assert float(recs[("table2_comparison", "rule", "ALL", "SR")]["mean"]) == pytest.approx(
        full["rule"]["overall"]["ALL"]["SR"]["mean"])

    md = (two_runs["full"] / "test_results.md").read_text()
    for label in ("Random", "Rule agent", "Shortest-path oracle", "Ours", "Ours (greedy)"):
        assert f"\n| {label} | " in md, label
    with open(two_runs["full"] / "test_results.csv") as f:
        methods = {r["method"] for r in csv.DictReader(f)}
    assert methods == {"ours", "ours_greedy", "random", "rule", "oracle"}

    from gmn.eval.run_results import format_results

    table = format_results(full)
    for label in ("Random", "Rule agent", "Shortest-path oracle", "Ours", "Ours (greedy)"):
        assert f"| {label} | " in table, label
    assert "| Shortest-path oracle | 100.0 ± 0.0 | 100.0 ± 0.0 |" in table


def test_run_test_writes_csv_and_markdown(two_runs):
    run = two_runs["full"]
    res = json.loads((run / "test_results.json").read_text())
    with open(run / "test_results.csv") as f:
        recs = list(csv.DictReader(f))
    overall = {(r["method"], r["bucket"]): r for r in recs if r["group"] == "overall"}
    for method in ("ours", "random"):
        assert float(overall[(method, "ALL")]["SR_mean"]) == pytest.approx(res[method]["overall"]["ALL"]["SR"]["mean"])
    md = (run / "test_results.md").read_text()
    assert md == run_markdown(res)
    assert f"| Ours | {cell(res, 'ours', 'ALL', 'SR')} |" in md
    assert "kitchen" in md


def test_several_runs_of_one_row_pool_over_runs(two_runs, tmp_path):
    a = tmp_path / "seed_a"
    b = tmp_path / "seed_b"
    for d, sr in ((a, 20.0), (b, 40.0)):
        d.mkdir()
        res = json.loads((two_runs["full"] / "test_results.json").read_text())
        res["ours"]["overall"]["ALL"]["SR"] = {"mean": sr, "std": 1.0}
        (d / "test_results.json").write_text(json.dumps(res))
    out = report(str(tmp_path / "seed_*"), out=str(tmp_path / "rep"), figures=False)
    md = Path(out["tables"]).read_text()
    row4 = next(line for line in md.splitlines() if line.startswith("| 4 | I |"))
    assert "30.00 ± 14.14 /" in row4  # mean and sample std of 20 and 40


def test_corrupt_partial_and_missing_runs_are_clear_messages(two_runs, tmp_path):
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    text = (two_runs["full"] / "test_results.json").read_text()
    (corrupt / "test_results.json").write_text(text[: len(text) // 2])  # a run killed mid-write
    partial = tmp_path / "partial"
    partial.mkdir()
    res = json.loads(text)
    del res["ours"]
    (partial / "test_results.json").write_text(json.dumps(res))
    empty = tmp_path / "empty"
    empty.mkdir()

    with pytest.raises(RunError, match="not valid JSON"):
        load_run(corrupt)
    with pytest.raises(RunError, match="missing results key 'ours'"):
        load_run(partial)
    with pytest.raises(RunError, match="no test_results.json"):
        load_run(empty)

    good = tmp_path / "good"
    shutil.copytree(two_runs["full"], good)
    out = report([str(good), str(corrupt), str(partial), str(empty), str(tmp_path / "nowhere")],
                 out=str(tmp_path / "rep"), figures=False)
    assert out["runs"] == 1 and len(out["skipped"]) == 4
    md = Path(out["tables"]).read_text()
    assert "Skipped runs" in md and str(corrupt) in md and "not valid JSON" in md

    with pytest.raises(SystemExit, match="no readable run"):
        report([str(corrupt), str(partial)], out=str(tmp_path / "rep2"))
    with pytest.raises(SystemExit, match="no runs given"):
        report([], out=str(tmp_path / "rep3"))


def test_gmn_test_on_the_val_split_writes_val_results_that_reports_refuse(eval_data, tmp_path):
    """``evaluation.split: val`` plays the val episodes into val_results.* (never test_results.*),
    counts how failed episodes ended, and ``gmn report`` refuses the file (tables are test figures)."""
    from gmn.eval.evaluate import run_test
    from gmn.eval.tables import RunError, load_run
    from eval_helpers import tiny_module

    module = tiny_module(eval_data, tmp_path, "--model.evaluation.split", "val", "--model.evaluation.runs", "2")
    res = run_test(module.policy, module.env_cfg, module.eval_cfg, run_dir=tmp_path, checkpoint=None)
    assert res["split"] == "val" and not (tmp_path / "test_results.json").exists()
    on_disk = json.loads((tmp_path / "val_results.json").read_text())
    assert on_disk["split"] == "val" and (tmp_path / "val_results.md").read_text().startswith("## Val results")
    assert (tmp_path / "val_results.csv").is_file()
    n = on_disk["episodes"]
    for name in ("ours", "random", "oracle"):
        f = on_disk[name]["failures"]
        per_run = [r["failures"] for r in on_disk[name]["runs"]]
        for r, run in zip(per_run, on_disk[name]["runs"]):  # failures + successes = all episodes of the run
            assert r["wrong_done"] + r["step_limit"] == round(n * (1 - run["overall"]["ALL"]["SR"] / 100))
        assert f["wrong_done"]["mean"] == sum(r["wrong_done"] for r in per_run) / len(per_run)
    assert on_disk["oracle"]["failures"]["wrong_done"]["mean"] == 0
    assert "Done away from the target" in (tmp_path / "val_results.md").read_text()
    with pytest.raises(RunError, match="'val' split"):
        load_run(tmp_path / "val_results.json")


def test_evaluation_split_rejects_an_unknown_split():
    from gmn.eval.config import EvalConfig

    with pytest.raises(ValueError, match="evaluation.split='train'"):
        EvalConfig(split="train")
