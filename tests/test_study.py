"""gmn study: the spec is validated, every run gets its own folder and config, a finished grid is not
run again, a killed study resumes from its last checkpoint, and the report has the claims."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from gmn.study import StudyError, load_spec, plan, stage_config, study

ROOT = Path(__file__).resolve().parents[1]
DEBUG = str(ROOT / "configs" / "debug.yaml")
LS_GS = str(ROOT / "configs" / "ablations" / "table4_3_ls_gs.yaml")


def write_spec(path: Path, **over) -> Path:
    spec = {"name": "t", "out": str(path.parent / "out"), "recipe": [DEBUG], "seeds": [0], "rows": {"full": []}}
    spec.update(over)
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize("over, message", [
    ({"rowz": {}}, "unknown key(s) ['rowz']"),
    ({"recipe": ["configs/nope.yaml"]}, "config 'configs/nope.yaml' not found"),
    ({"recipe": []}, "'recipe' must be a non-empty list"),
    ({"seeds": [0, 0]}, "lists a seed twice"),
    ({"seeds": ["a"]}, "'seeds' must be a non-empty list of integers"),
    ({"rows": {"a/b": []}}, "row name 'a/b'"),
    ({"rows": {"x": ["missing.yaml"]}}, "config 'missing.yaml' not found"),
    ({"workers": 0}, "'workers' must be an integer >= 1"),
    ({"publish": 3}, "'publish' must be a folder path"),
])
def test_a_bad_spec_names_the_key_and_what_was_expected(tmp_path, over, message):
    with pytest.raises(StudyError, match=None) as e:
        load_spec(write_spec(tmp_path / "s.yaml", **over))
    assert message in str(e.value)


def test_each_run_has_its_own_folders_seed_and_overlays(tmp_path):
    spec = load_spec(write_spec(tmp_path / "s.yaml", seeds=[0, 3], rows={"full": [], "ls_gs": [LS_GS]}))
    runs = plan(spec)
    assert [r.name for r in runs] == ["full/seed0", "ls_gs/seed0", "full/seed3", "ls_gs/seed3"]  # seed-major
    r = runs[3]
    cfg = stage_config(spec, 0, r.row, r.seed, r.dir)
    assert cfg["seed_everything"] == 3
    assert cfg["model"]["config"]["temporal_scan"] is False  # the overlay, merged into the stage
    assert cfg["model"]["config"]["d_model"] == 16  # the stage's own fields kept
    assert cfg["trainer"]["default_root_dir"] == str(r.dir / "stage0")
    assert all(lg["init_args"]["save_dir"] == str(r.dir / "stage0") for lg in cfg["trainer"]["logger"])


def _progress_text(s: str) -> list[str]:
    return [line for line in s.splitlines() if line.startswith("gmn study:")]


def test_study_runs_the_grid_skips_done_runs_and_reports(tiny_bench, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a published report names its runs relative to the working directory
    spec_path = write_spec(
        tmp_path / "s.yaml", seeds=[0, 1], rows={"full": [], "ls_gs": [LS_GS]}, workers=2, threads_per_worker=1,
        recipe=[DEBUG, {"config": DEBUG, "args": ["--model.algo.algorithm=ppo"]}],
        args=[f"--model.env.data_dir={tiny_bench}", "--trainer.enable_progress_bar=false"],
        test_args=["--model.evaluation.test_episodes_per_room_type=2", "--model.evaluation.runs=2"])
    spec = yaml.safe_load(spec_path.read_text())
    spec["publish"] = str(tmp_path / "pub")
    spec_path.write_text(yaml.safe_dump(spec))
    out = study(str(spec_path))
    assert (out["done"], out["total"], out["failed"]) == (4, 4, [])
    printed = _progress_text(capsys.readouterr().out)
    assert any("4/4 runs done" in line and "ETA 0m00s" in line for line in printed), printed
    run = tmp_path / "out" / "ls_gs" / "seed1"
    info = json.loads((run / "run.json").read_text())
    assert info["status"] == "done" and len(info["stages"]) == 2 and info["seed"] == 1
    stage1 = yaml.safe_load((run / "stage1.yaml").read_text())
    assert stage1["model"]["algo"]["init_weights"] == info["stages"][0]["best"]  # chained stages
    res = json.loads((run / "test_results.json").read_text())
    assert res["model_config"]["temporal_scan"] is False and res["checkpoint"] == info["stages"][1]["best"]
    md = Path(out["report"]).read_text()
    assert "The paper's claims" in md and "TS improves on LS + GS" in md
    assert len(json.loads((tmp_path / "out" / "report" / "claims.json").read_text())) == 12

    # Every finished run was published (compact results, configs, run.json) with the study's report.
    pub = tmp_path / "pub"
    for name in ("full/seed0", "full/seed1", "ls_gs/seed0", "ls_gs/seed1"):
        files = {p.name for p in (pub / "runs" / name).iterdir()}
        assert {"run.json", "test_results.json", "test_results.md", "stage0.yaml", "stage1.yaml"} <= files
        assert "runs" not in json.loads((pub / "runs" / name / "test_results.json").read_text())["ours"]
    assert json.loads((pub / "study.json").read_text())["state"] == "done"
    assert "ls_gs/seed1" in (pub / "tables.md").read_text() and str(tmp_path) not in (pub / "tables.csv").read_text()

    # Done runs are skipped; a run without its test results (here and published) runs only `gmn test` again.
    (tmp_path / "out" / "full" / "seed0" / "test_results.json").unlink()
    (pub / "runs" / "full" / "seed0" / "test_results.json").unlink()
    stamps = {p: p.stat().st_mtime for p in (tmp_path / "out").rglob("stage*.log")}
    out = study(str(spec_path))
    assert out["done"] == 4
    assert stamps == {p: p.stat().st_mtime for p in (tmp_path / "out").rglob("stage*.log")}
    assert (tmp_path / "out" / "full" / "seed0" / "test.log").read_text().count("$ ") == 2
    assert (pub / "runs" / "full" / "seed0" / "test_results.json").is_file()  # published again

    # A new checkout (the study folder gone, the published folder committed) trains nothing again.
    import shutil

    shutil.rmtree(tmp_path / "out")
    out = study(str(spec_path), report=False)
    assert out["done"] == 4 and not list((tmp_path / "out").rglob("stage*.log"))
    assert "4 run(s) taken from" in capsys.readouterr().out

    # A changed recipe is refused: for the three runs that finished under the old one (before any work),
    # as for the one that started under it.
    (tmp_path / "out" / "full" / "seed0" / "test_results.json").unlink()
    (pub / "runs" / "full" / "seed0" / "test_results.json").unlink()
    spec = yaml.safe_load(spec_path.read_text())
    spec["args"].append("--model.algo.lr=0.01")
    spec_path.write_text(yaml.safe_dump(spec))
    with pytest.raises(SystemExit, match=r"3 finished run\(s\) .* another recipe"):
        study(str(spec_path))


def test_a_killed_study_resumes_the_cut_stage_from_its_last_checkpoint(tiny_bench, tmp_path):
    spec_path = write_spec(
        tmp_path / "s.yaml", threads_per_worker=1,
        args=[f"--model.env.data_dir={tiny_bench}", "--trainer.enable_progress_bar=false",
              "--model.algo.total_env_steps=2400", "--trainer.val_check_interval=1000"],
        test_args=["--model.evaluation.test_episodes_per_room_type=2", "--model.evaluation.runs=1"])
    stage = tmp_path / "out" / "full" / "seed0" / "stage0"
    proc = subprocess.Popen([sys.executable, "-m", "gmn.cli", "study", "--config", str(spec_path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 120
    while not list(stage.rglob("last.ckpt")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert list(stage.rglob("last.ckpt")), "no periodic last.ckpt within 120 s"
    proc.send_signal(signal.SIGTERM)
    text = proc.communicate(timeout=60)[0]
    assert proc.returncode != 0 and "interrupted" in text, text
    assert not (tmp_path / "out" / "full" / "seed0" / "test_results.json").exists()
    log = stage.parent / "stage0.log"
    size = log.stat().st_size
    time.sleep(1.0)
    assert log.stat().st_size == size  # the fit child was stopped with the study
    out = study(str(spec_path), report=False)
    assert out["done"] == 1
    attempts = [line for line in log.read_text().splitlines() if line.startswith("# ")]
    assert len(attempts) == 2 and "--ckpt_path" in attempts[1] and "--ckpt_path" not in attempts[0]


def test_a_stage_that_stopped_short_of_its_budget_is_not_taken_as_finished(tmp_path):
    import torch

    from gmn.study import best_checkpoint

    d = tmp_path / "stage0" / "csv" / "version_0" / "checkpoints"
    d.mkdir(parents=True)
    best = d / "best-step=4.ckpt"
    torch.save({}, best)
    cb = {"ModelCheckpoint{'monitor': 'val/SR'}": {"best_model_path": str(best)}}
    torch.save({"gmn": {"env_steps": 64, "algo": {"total_env_steps": 128}}, "callbacks": cb}, d / "last.ckpt")
    with pytest.raises(StudyError, match="stopped at 64 of 128 env steps"):
        best_checkpoint(tmp_path / "stage0")
    torch.save({"gmn": {"env_steps": 128, "algo": {"total_env_steps": 128}}, "callbacks": cb}, d / "last.ckpt")
    assert best_checkpoint(tmp_path / "stage0") == best


def test_a_second_study_on_the_same_folder_is_refused(tmp_path):
    import fcntl

    spec_path = write_spec(tmp_path / "s.yaml")
    (tmp_path / "out").mkdir()
    with (tmp_path / "out" / ".study.lock").open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running study holds it
        with pytest.raises(SystemExit, match="another `gmn study` is running"):
            study(str(spec_path))


def test_until_parses_clock_times_iso_and_offsets():
    import datetime as dt

    from gmn.study import parse_until

    now = dt.datetime(2026, 12, 22, 1, 30).timestamp()
    assert parse_until(None, now) is None
    assert parse_until("+90m", now) == now + 5400 and parse_until("+2h", now) == now + 7200
    assert parse_until("02:10", now) == dt.datetime(2026, 12, 22, 2, 10).timestamp()
    assert parse_until("01:00", now) == dt.datetime(2026, 12, 23, 1, 0).timestamp()  # the next 01:00
    assert parse_until("2026-12-22T03:00", now) == dt.datetime(2026, 12, 22, 3, 0).timestamp()
    with pytest.raises(StudyError, match="expected HH:MM"):
        parse_until("soon", now)


def _published_run(spec_path: Path, row: str, seed: int, wall_s: float, digest: str | None = None) -> Path:
    from gmn.study import spec_digest

    spec = load_spec(spec_path)
    d = spec.publish / "runs" / row / f"seed{seed}"
    d.mkdir(parents=True)
    (d / "test_results.json").write_text(json.dumps({"ours": {"SR": 50.0}}))
    (d / "run.json").write_text(json.dumps({"status": "done", "row": row, "seed": seed, "wall_s": wall_s,
                                            "spec_digest": digest or spec_digest(spec, row, seed)}))
    return d


def test_a_run_that_cannot_finish_before_until_is_not_started(tmp_path, capsys):
    spec_path = write_spec(tmp_path / "s.yaml", seeds=[0, 1], publish=str(tmp_path / "pub"))
    _published_run(spec_path, "full", 0, wall_s=3600.0)  # a row's runs take an hour
    out = study(str(spec_path), report=False, until="+10m")
    text = capsys.readouterr().out
    assert out["done"] == 1 and "sitting over" in text and "start full/seed1" not in text
    assert json.loads((tmp_path / "out" / "study.json").read_text())["state"] == "paused"


def test_a_published_run_of_another_experiment_is_not_taken(tmp_path, capsys):
    from gmn.study import expected_wall, restore_published

    spec_path = write_spec(tmp_path / "s.yaml", seeds=[0, 1, 2], publish=str(tmp_path / "pub"))
    _published_run(spec_path, "full", 0, wall_s=600.0)
    _published_run(spec_path, "full", 1, wall_s=900.0, digest="0123456789abcdef")
    spec = load_spec(spec_path)
    runs = plan(spec)
    dry = study(str(spec_path), dry_run=True)  # a new checkout's dry run counts the published run, copies nothing
    assert dry["done"] == 1 and "full/seed0                   done (published" in capsys.readouterr().out
    assert not runs[0].done()
    assert restore_published(spec, runs) == ["full/seed0"]
    assert "not a finished run of this spec" in capsys.readouterr().out
    assert runs[0].done() and not runs[1].done()
    assert expected_wall(runs[2], runs) == 600.0


def test_a_failing_report_does_not_stop_the_study(tmp_path, capsys, monkeypatch):
    import gmn.eval.report

    def broken(*a, **k):
        raise RuntimeError("figure backend gone")

    monkeypatch.setattr(gmn.eval.report, "report", broken)
    spec_path = write_spec(tmp_path / "s.yaml", publish=str(tmp_path / "pub"))
    _published_run(spec_path, "full", 0, wall_s=60.0)
    out = study(str(spec_path), report=False)
    assert out["done"] == 1
    printed = capsys.readouterr().out
    assert "WARNING: publishing the report" in printed and "figure backend gone" in printed


def test_rows_limits_a_sitting_to_the_named_rows(tmp_path, capsys):
    spec_path = write_spec(tmp_path / "s.yaml", rows={"full": [], "ls_gs": [LS_GS]}, publish=str(tmp_path / "pub"))
    _published_run(spec_path, "full", 0, wall_s=60.0)
    out = study(str(spec_path), report=False, rows="full")  # full is done: nothing runs, ls_gs is left
    text = capsys.readouterr().out
    assert out["done"] == 1 and "start ls_gs" not in text and "sitting over (--rows full)" in text
    assert json.loads((tmp_path / "out" / "study.json").read_text())["state"] == "paused"
    with pytest.raises(SystemExit, match=r"unknown: \['nope'\]"):
        study(str(spec_path), rows="full,nope")


REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", sorted((REPO / "configs/studies").glob("*.yaml")), ids=lambda p: p.stem)
def test_the_shipped_study_specs_load_and_every_stage_merges(path, tmp_path, monkeypatch):
    from gmn.models.config import ModelConfig

    monkeypatch.chdir(REPO)  # a spec's recipe and overlay paths are relative to the repository root
    spec = load_spec(path)
    runs = plan(spec)
    assert len(runs) == len(spec.rows) * len(spec.seeds) > 0
    for row in spec.rows:  # every row's overlays merge into every stage into a valid model config
        for i in range(len(spec.recipe)):
            merged = stage_config(spec, i, row, spec.seeds[-1], tmp_path / row)
            assert merged["seed_everything"] == spec.seeds[-1]
            ModelConfig(**merged["model"]["config"])


def test_a_finished_run_of_another_recipe_is_refused_not_counted(tmp_path, capsys):
    # A recipe file changed after a run finished: its results must not count as this spec's.
    from gmn.study import spec_digest

    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(Path(DEBUG).read_text())
    spec_path = write_spec(tmp_path / "s.yaml", recipe=[str(recipe)], seeds=[0, 1])
    spec = load_spec(spec_path)
    for r in plan(spec):  # two finished runs of the recipe as it was
        r.dir.mkdir(parents=True)
        (r.dir / "test_results.json").write_text(json.dumps({"ours": {"SR": 50.0}}))
        (r.dir / "run.json").write_text(json.dumps({"status": "done", "wall_s": 60.0,
                                                    "spec_digest": spec_digest(spec, r.row, r.seed)}))
    assert study(str(spec_path), dry_run=True)["done"] == 2
    recipe.write_text(Path(DEBUG).read_text() + "\n# changed\n")
    capsys.readouterr()
    dry = study(str(spec_path), dry_run=True)
    assert dry["done"] == 0 and "done with another recipe" in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r"2 finished run\(s\) .* another recipe.*full/seed0: digest"):
        study(str(spec_path), report=False)
    for r in plan(spec):  # unfinished now: the run itself refuses the folder, before any work
        (r.dir / "test_results.json").unlink()
    with pytest.raises(SystemExit, match="started with another recipe"):
        study(str(spec_path), report=False)
