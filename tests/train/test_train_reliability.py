"""Nothing lost, nothing silent: checkpoints, resume, first-use generation, the CLI's refusals.

The kill-and-resume trial with many random kills is ``test_kill_and_resume_trial`` (slow); the
default run kills once in the middle of a checkpoint write.
"""

from __future__ import annotations

import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from train_helpers import CONFIGS, debug_args
from gmn.train.cli import lightning_main

HERE = Path(__file__).resolve().parent
STEPS_PER_UPDATE = 16  # configs/debug.yaml: 2 envs x 8 rollout steps


def _ckpt_meta(path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)["gmn"]


def csv_args(data_dir: Path, run_dir: Path, *extra: str) -> list[str]:
    """debug.yaml with its CSV logger writing under ``run_dir`` (no W&B)."""
    return ["--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(data_dir),
            "--trainer.default_root_dir", str(run_dir), "--trainer.enable_progress_bar", "false",
            "--trainer.logger", json.dumps([{"class_path": "lightning.pytorch.loggers.CSVLogger",
                                             "init_args": {"save_dir": str(run_dir), "name": "csv"}}]), *extra]


# ---- 1. last.ckpt is the latest state; resume continues the run --------------------------------------

def test_last_ckpt_is_the_state_at_the_end_of_fit(tiny_data, tmp_path):
    # val/SR is monitored at update 2 only; ModelCheckpoint(save_last=True) alone leaves last.ckpt there.
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path, "--model.algo.total_env_steps", "48",
                                             "--trainer.val_check_interval", "2")])
    last = Path(cli.trainer.checkpoint_callback.last_model_path)
    assert last.name == "last.ckpt" and last.parent == tmp_path / "checkpoints"
    meta = _ckpt_meta(last)
    assert meta["env_steps"] == 48 and meta["updates"] == 3


def test_resume_continues_the_same_run_folder_and_csv(tiny_data, tmp_path):
    val = ("--trainer.val_check_interval", "2")
    cli = lightning_main(["fit", *csv_args(tiny_data, tmp_path, "--model.algo.total_env_steps", "48", *val)])
    version = Path(cli.trainer.log_dir)
    ckpts = version / "checkpoints"
    assert _ckpt_meta(ckpts / "last.ckpt")["env_steps"] == 48
    # Resume from the best checkpoint (32 env steps, validated at update 2): the CSV row logged after
    # it (48) belongs to the abandoned stretch and is logged again, not twice.
    best = next(ckpts.glob("best-*.ckpt"))
    assert _ckpt_meta(best)["env_steps"] == 32
    cli2 = lightning_main(["fit", *csv_args(tiny_data, tmp_path, "--model.algo.total_env_steps", "64", *val),
                           "--ckpt_path", str(best)])
    assert Path(cli2.trainer.log_dir) == version
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == [version.name]  # no version_1
    assert _ckpt_meta(ckpts / "last.ckpt")["env_steps"] == 64
    with open(version / "metrics.csv", newline="") as f:
        train_steps = [float(r["env_steps"]) for r in csv.DictReader(f) if r.get("train/loss")]
    assert train_steps == [16.0, 32.0, 48.0, 64.0]
    assert cli2.trainer.checkpoint_callback.best_model_score is not None  # best tracking carried over
    # A second resume (from the resumed run's own last.ckpt) stays in the same folder too.
    cli3 = lightning_main(["fit", *csv_args(tiny_data, tmp_path, "--model.algo.total_env_steps", "80", *val),
                           "--ckpt_path", str(ckpts / "last.ckpt")])
    assert Path(cli3.trainer.log_dir) == version
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == [version.name]
    assert _ckpt_meta(ckpts / "last.ckpt")["env_steps"] == 80
    with open(version / "metrics.csv", newline="") as f:
        train_steps = [float(r["env_steps"]) for r in csv.DictReader(f) if r.get("train/loss")]
    assert train_steps == [16.0, 32.0, 48.0, 64.0, 80.0]


def _progress(path: Path) -> list[tuple[int, int]]:
    if not path.is_file():
        return []
    return [tuple(map(int, line.split())) for line in path.read_text().splitlines() if line.strip()]


def _killable(tiny_data: Path, run_dir: Path, progress: Path, slow: bool, every: int) -> subprocess.Popen:
    """A long fit (every update logged to ``progress``), resumed from last.ckpt when there is one."""
    last = run_dir / "checkpoints" / "last.ckpt"
    args = [sys.executable, str(HERE / "killable_fit.py"), str(progress), *(["slow"] if slow else []), "--",
            *debug_args(tiny_data, run_dir, "--model.algo.total_env_steps", "100000",
                        "--trainer.val_check_interval", "100000",
                        "--trainer.callbacks+=gmn.train.checkpoints.LatestCheckpoint",
                        f"--trainer.callbacks.every_n_updates={every}"),
            *(["--ckpt_path", str(last)] if last.is_file() else [])]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _wait_for(cond, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            raise AssertionError(f"fit exited early ({proc.returncode}): {proc.stderr.read().decode()[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError("timed out waiting for the training subprocess")
        time.sleep(0.02)


def kill_and_check(tiny_data: Path, run_dir: Path, progress: Path, every: int, slow: bool,
                   delay_s: float) -> dict:
    """Start a fit, kill -9 it ``delay_s`` after its first checkpoint (or mid-write with ``slow``);
    returns what was done, what last.ckpt holds and whether it loads."""
    marker = progress.parent / (progress.name + ".writing")
    marker.unlink(missing_ok=True)
    proc = _killable(tiny_data, run_dir, progress, slow, every)
    last = run_dir / "checkpoints" / "last.ckpt"
    start = len(_progress(progress))
    if slow:
        _wait_for(lambda: last.is_file() and len(_progress(progress)) > start, proc)
        marker.unlink(missing_ok=True)
        _wait_for(marker.exists, proc)  # the next checkpoint write has started
    else:
        _wait_for(lambda: len(_progress(progress)) > start, proc)
        time.sleep(delay_s)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = _progress(progress)[-1][1]
    if slow:  # killed while saving the update after the last progress line: that update was done too
        done += STEPS_PER_UPDATE
    try:
        saved = _ckpt_meta(last)["env_steps"] if last.is_file() else 0
        corrupt = False
    except Exception:  # noqa: BLE001 - a checkpoint that does not load is what this counts
        saved, corrupt = None, True
    stale = list((run_dir / "checkpoints").glob(".last.ckpt.*.tmp"))
    return {"done": done, "saved": saved, "lost": None if corrupt else done - saved, "corrupt": corrupt,
            "stale_tmp": len(stale)}


@pytest.mark.slow
def test_kill_9_in_the_middle_of_a_checkpoint_write_loses_at_most_one_interval(tiny_data, tmp_path):
    every = 2
    r = kill_and_check(tiny_data, tmp_path / "run", tmp_path / "progress.txt", every, slow=True, delay_s=0)
    assert not r["corrupt"]
    assert r["stale_tmp"] == 1  # the half-written file is beside last.ckpt, never in its place
    assert 0 <= r["lost"] <= every * STEPS_PER_UPDATE
    # Resume: continues from last.ckpt's counters and removes the half-written temp file.
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "run", "--model.algo.total_env_steps",
                                             str(r["saved"] + STEPS_PER_UPDATE)), "--ckpt_path", str(last)])
    assert cli.model.env_steps == r["saved"] + STEPS_PER_UPDATE
    assert not list((tmp_path / "run" / "checkpoints").glob(".last.ckpt.*.tmp"))


@pytest.mark.slow
def test_kill_and_resume_trial(tiny_data, tmp_path):
    """N kill -9 at random moments of one run (each followed by a resume from last.ckpt): every
    checkpoint loads and at most one interval of env steps is lost at each kill."""
    every, kills = 2, int(os.environ.get("GMN_KILL_TRIAL_N", "10"))
    rng = random.Random(int(os.environ.get("GMN_KILL_TRIAL_SEED", "0")))
    run_dir, progress = tmp_path / "run", tmp_path / "progress.txt"
    results = []
    for k in range(kills):
        slow = k % 3 == 2  # every third kill lands in the middle of a write
        results.append(kill_and_check(tiny_data, run_dir, progress, every, slow=slow, delay_s=rng.uniform(0.0, 6.0)))
    print("\nkill | env steps done | in last.ckpt | lost | corrupt | mid-write")
    for k, r in enumerate(results):
        print(f"{k:4d} | {r['done']:14d} | {r['saved']} | {r['lost']} | {r['corrupt']} | {k % 3 == 2}")
    assert not any(r["corrupt"] for r in results)
    assert all(0 <= r["lost"] <= every * STEPS_PER_UPDATE for r in results)


# ---- atomic writes, a full disk (14) ----------------------------------------------------------------

class _FailingFile:
    """A checkpoint temp file whose second write fails with ``err``."""

    def __init__(self, f, err: OSError):
        self.f, self.err, self.writes = f, err, 0

    def write(self, b):
        self.writes += 1
        if self.writes > 1:
            raise self.err
        return self.f.write(b)

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


@pytest.mark.parametrize("errno_name", ["EIO", "ENOSPC"])
def test_a_failed_checkpoint_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch, errno_name):
    import errno

    from gmn.train import checkpoint_io

    io = checkpoint_io.AtomicCheckpointIO()
    path = tmp_path / "last.ckpt"
    io.save_checkpoint({"env_steps": 1, "w": torch.ones(3)}, path)
    real_open = checkpoint_io._open_for_write
    code = getattr(errno, errno_name)
    monkeypatch.setattr(checkpoint_io, "_open_for_write",
                        lambda p: _FailingFile(real_open(p), OSError(code, os.strerror(code))))
    with pytest.raises(OSError) as info:
        io.save_checkpoint({"env_steps": 2, "w": torch.zeros(100_000)}, path)
    if errno_name == "ENOSPC":  # not torch's "[enforce fail at inline_container.cc]"
        assert "no space left on device while writing" in str(info.value) and str(path) in str(info.value)
        assert "intact" in str(info.value)
    assert torch.load(path, weights_only=False)["env_steps"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last.ckpt"]  # no temp file left behind


def test_disk_full_is_reported_as_such(tmp_path, monkeypatch):
    # /dev/full: every write fails with ENOSPC, as on a full disk.
    from gmn.train import checkpoint_io

    monkeypatch.setattr(checkpoint_io, "_open_for_write", lambda p: open("/dev/full", "wb"))
    with pytest.raises(OSError, match="no space left on device while writing .*last.ckpt"):
        checkpoint_io.AtomicCheckpointIO().save_checkpoint({"w": torch.zeros(100_000)}, tmp_path / "last.ckpt")


# ---- 6. the run's config.yaml replays ------------------------------------------------------------------

def test_the_saved_config_yaml_replays_the_run(tiny_data, tmp_path):
    from gmn.train.callbacks import parameter_digest

    cli = lightning_main(["fit", *debug_args(tiny_data, tmp_path / "a", "--model.algo.total_env_steps", "32")])
    saved = tmp_path / "a" / "config.yaml"
    text = saved.read_text()
    assert "Unable to serialize" not in text
    cli2 = lightning_main(["fit", "--config", str(saved), "--trainer.default_root_dir", str(tmp_path / "b")])
    assert cli2.model.env_steps == 32
    assert parameter_digest(cli2.model) == parameter_digest(cli.model)  # the same run, bit for bit
    assert (tmp_path / "b" / "checkpoints" / "last.ckpt").is_file()  # the defaults are still added


# ---- 7. architecture flags on resume ------------------------------------------------------------------

def test_resume_refuses_an_architecture_other_than_the_checkpoints(tiny_data, tmp_path):
    # Only the checkpoint's hyper_parameters are read before the refusal: no training needed to make one.
    last = str(tmp_path / "last.ckpt")
    torch.save({"hyper_parameters": {"config": {"d_model": 16, "memory_mode": "stream"}}}, last)
    with pytest.raises(ValueError, match=r"model\.config\.d_model=32 differs from the checkpoint's 16"):
        lightning_main(["fit", *debug_args(tiny_data, tmp_path, "--model.config.d_model", "32"), "--ckpt_path", last])
    # Given explicitly, even a value equal to the default is refused (ModelConfig's d_model is 256).
    with pytest.raises(ValueError, match=r"model\.config\.d_model=256"):
        lightning_main(["fit", *debug_args(tiny_data, tmp_path, "--model.config.d_model", "256"), "--ckpt_path", last])
    with pytest.raises(ValueError, match="no such file"):
        lightning_main(["fit", *debug_args(tiny_data, tmp_path), "--ckpt_path", str(tmp_path / "nope.ckpt")])


# ---- 3. gmn test on an untrained policy -------------------------------------------------------------

def test_gmn_test_refuses_without_a_checkpoint(tiny_data, tmp_path):
    with pytest.raises(ValueError, match="--allow_untrained"):
        lightning_main(["test", *debug_args(tiny_data, tmp_path)])
    assert not (tmp_path / "test_results.json").exists()
    lightning_main(["test", *debug_args(tiny_data, tmp_path, "--model.evaluation.test_episodes_per_room_type", "1",
                                        "--model.evaluation.runs", "1"), "--allow_untrained", "true"])
    assert json.loads((tmp_path / "test_results.json").read_text())["checkpoint"] is None


# ---- 2. first-use generation never deletes real data --------------------------------------------------

def test_first_use_generation_refuses_a_folder_it_did_not_make(tmp_path):
    # The AI2-THOR offline layout: scene folders without metadata.json, no splits.json.
    real = tmp_path / "AI2Thor_offline_data_2.0.2"
    (real / "FloorPlan1").mkdir(parents=True)
    (real / "FloorPlan1" / "graph.json").write_text("{}")
    with pytest.raises(ValueError, match=r"refusing to generate .*AI2Thor_offline_data_2\.0\.2.*FloorPlan1/"):
        lightning_main(["fit", *debug_args(real, tmp_path / "run")])
    assert (real / "FloorPlan1" / "graph.json").read_text() == "{}"
    assert sorted(p.name for p in real.iterdir()) == ["FloorPlan1"]


def test_generation_adopts_its_own_folders_and_says_where(tmp_path, capsys):
    from gmn.envs.synth.generate import MARKER, claim_output_folder

    old = tmp_path / "old"  # made by gmn before the marker existed
    (old / "FloorPlan1").mkdir(parents=True)
    (old / "FloorPlan1" / "metadata.json").write_text(json.dumps({"generator": "gmn-synth 0.1.0"}))
    (old / "splits.json").write_text("{}")
    claim_output_folder(old)
    assert (old / MARKER).is_file()
    other = tmp_path / "other"
    (other / "FloorPlan1").mkdir(parents=True)
    (other / "FloorPlan1" / "metadata.json").write_text(json.dumps({"scene": "FloorPlan1"}))  # not ours
    with pytest.raises(ValueError, match="not made by `gmn data synth`"):
        claim_output_folder(other)
    new = tmp_path / "new" / "deeper"
    claim_output_folder(new)
    assert (new / MARKER).is_file()
    with pytest.raises(ValueError, match="not a folder"):
        claim_output_folder(old / "splits.json")


# ---- 15 and the smaller ones: YAML errors, --help, warnings, progress bar ------------------------------

def test_a_yaml_syntax_error_names_the_file(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("model:\n  algo: {lr: 0.1\n  env: [\n")
    with pytest.raises(ValueError, match=r"config .*broken\.yaml: YAML syntax error at line \d+, column \d+"):
        lightning_main(["fit", "--config", str(bad)])


def test_fit_help_shows_field_docstrings(capsys):
    with pytest.raises(SystemExit):
        lightning_main(["fit", "--help"])
    out = capsys.readouterr().out
    assert "Adam learning rate." in out  # AlgoConfig.lr's docstring
    assert "Root of the offline scenes" in out  # EnvConfig.data_dir's


def test_no_args_warning_and_no_negative_epoch_in_the_progress_bar(tiny_data, tmp_path, monkeypatch):
    import warnings

    from gmn.train.progress import GmnProgressBar

    args = ["fit", "--config", str(CONFIGS / "debug.yaml"), "--model.env.data_dir", str(tiny_data),
            "--trainer.default_root_dir", str(tmp_path), "--trainer.logger", "false"]
    monkeypatch.setattr(sys, "argv", ["gmn", *args])  # as the console script runs it
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cli = lightning_main(args, run=False)
    assert not [w for w in caught if "args parameter" in str(w.message)]
    assert not [w for w in caught if "Unable to serialize" in str(w.message)]
    bars = [c for c in cli.trainer.callbacks if isinstance(c, GmnProgressBar)]
    assert len(bars) == 1
    assert "-" not in bars[0]._get_train_description(0) and "Epoch" not in bars[0]._get_train_description(0)
