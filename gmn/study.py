"""``gmn study``: a grid of configs × seeds from one YAML, resumable, each run ending in ``gmn test``.

    gmn study --config configs/studies/ablations.yaml            # run (or resume) the grid
    gmn study --config configs/studies/ablations.yaml --dry_run true   # the plan: done / pending

A run is one (row, seed): the recipe's stages (``gmn fit`` configs, each later stage starting from
the previous stage's best checkpoint as ``algo.init_weights``) with the row's overlay configs merged
into every stage, then ``gmn test`` on the last stage's best checkpoint. Layout (docs/studies.md)::

    <out>/study.yaml              the spec as run          <out>/study.json   plan, status, commit
    <out>/<row>/seed<k>/run.json  stages, walls, commit    <out>/<row>/seed<k>/stage<i>.yaml / .log
    <out>/<row>/seed<k>/stage<i>/ the stage's logs and checkpoints
    <out>/<row>/seed<k>/test_results.json   written last: its presence marks the run done

A killed study resumes: a done run is skipped, a finished stage is not trained again, a stage cut
short continues from its ``last.ckpt`` (``gmn fit --ckpt_path``). A run whose spec (recipe, overlays,
args, seed) changed since it started is refused rather than mixed. Each stage runs as its own
``gmn`` process, so a crash ends one run, not the study; ``workers`` runs go side by side.
"""

from __future__ import annotations

import contextlib
import copy
import fcntl
import io
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

SPEC_KEYS = {"name", "out", "recipe", "seeds", "rows", "args", "test_args", "workers", "threads_per_worker", "report",
             "publish"}
_ROW_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class StudyError(ValueError):
    """A study spec or study folder that cannot be run as asked; the message says what to change."""


@dataclass
class Stage:
    config: str  # a `gmn fit` YAML
    args: list[str] = field(default_factory=list)  # extra `gmn fit` arguments for this stage only


@dataclass
class StudySpec:
    name: str
    out: Path
    recipe: list[Stage]
    seeds: list[int]
    rows: dict[str, list[str]]  # row name -> overlay YAMLs merged into every stage, in order
    args: list[str] = field(default_factory=list)  # extra `gmn fit` arguments for every stage
    test_args: list[str] = field(default_factory=list)  # extra `gmn test` arguments
    workers: int = 1
    threads_per_worker: int = 0  # OMP/MKL threads per run; 0 = torch's default
    report_memory_length: Optional[int] = None  # the T whose runs fill the tables (a T sweep feeds Fig. 4)
    publish: Optional[Path] = None  # a folder in the repository: each finished run's results are copied there
    path: Optional[Path] = None


def _str_list(value: Any, where: str) -> list[str]:
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(v, (str, int, float)) for v in value):
        raise StudyError(f"{where}: expected a list of strings, got {value!r}")
    return [str(v) for v in value]


def load_spec(path: str | os.PathLike) -> StudySpec:
    """Read and validate a study YAML (every problem names the key and what was expected)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise StudyError(f"study config {str(p)!r}: no such file")
    try:
        raw = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise StudyError(f"study config {p}: YAML syntax error: {e}") from None
    if not isinstance(raw, dict):
        raise StudyError(f"study config {p}: expected a mapping with keys {sorted(SPEC_KEYS)}, got {type(raw).__name__}")
    unknown = sorted(set(raw) - SPEC_KEYS)
    if unknown:
        raise StudyError(f"study config {p}: unknown key(s) {unknown}; expected some of {sorted(SPEC_KEYS)}")
    for key in ("out", "recipe", "seeds", "rows"):
        if key not in raw:
            raise StudyError(f"study config {p}: missing key {key!r}")
    recipe = raw["recipe"]
    if not isinstance(recipe, list) or not recipe:
        raise StudyError(f"study config {p}: 'recipe' must be a non-empty list of `gmn fit` configs, got {recipe!r}")
    stages = []
    for i, s in enumerate(recipe):
        if isinstance(s, str):
            s = {"config": s}
        if not isinstance(s, dict) or "config" not in s or set(s) - {"config", "args"}:
            raise StudyError(f"study config {p}: recipe[{i}] must be a config path or {{config: PATH, args: [...]}}, "
                             f"got {s!r}")
        stages.append(Stage(str(s["config"]), _str_list(s.get("args"), f"study config {p}: recipe[{i}].args")))
    seeds = raw["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise StudyError(f"study config {p}: 'seeds' must be a non-empty list of integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise StudyError(f"study config {p}: 'seeds' lists a seed twice: {seeds}")
    rows = raw["rows"]
    if not isinstance(rows, dict) or not rows:
        raise StudyError(f"study config {p}: 'rows' must map row names to lists of overlay configs, got {rows!r}")
    overlays = {}
    for name, files in rows.items():
        if not isinstance(name, str) or not _ROW_NAME.match(name):
            raise StudyError(f"study config {p}: row name {name!r} must be letters, digits, '_', '-' or '.' "
                             "(it names a folder)")
        overlays[name] = _str_list(files, f"study config {p}: rows.{name}")
    for cfg in [s.config for s in stages] + [f for fs in overlays.values() for f in fs]:
        if not Path(cfg).is_file():
            raise StudyError(f"study config {p}: config {cfg!r} not found (paths are relative to the working "
                             f"directory, {os.getcwd()})")
    workers, threads = raw.get("workers", 1), raw.get("threads_per_worker", 0)
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise StudyError(f"study config {p}: 'workers' must be an integer >= 1, got {workers!r}")
    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 0:
        raise StudyError(f"study config {p}: 'threads_per_worker' must be an integer >= 0, got {threads!r}")
    rep = raw.get("report") or {}
    if not isinstance(rep, dict) or set(rep) - {"memory_length"} or not isinstance(rep.get("memory_length", 1), int):
        raise StudyError(f"study config {p}: 'report' must be {{memory_length: T}} (the T whose runs fill the "
                         f"tables), got {rep!r}")
    pub = raw.get("publish")
    if pub is not None and (not isinstance(pub, str) or not pub.strip()):
        raise StudyError(f"study config {p}: 'publish' must be a folder path (e.g. docs/results/<study>), got {pub!r}")
    return StudySpec(name=str(raw.get("name") or p.stem), report_memory_length=rep.get("memory_length"),
                     out=Path(str(raw["out"])), recipe=stages, seeds=seeds, publish=Path(pub) if pub else None,
                     rows=overlays, args=_str_list(raw.get("args"), f"study config {p}: args"),
                     test_args=_str_list(raw.get("test_args"), f"study config {p}: test_args"),
                     workers=workers, threads_per_worker=threads, path=p)


# --------------------------------------------------------------------------- one run's configs

def deep_merge(base: dict, over: dict) -> dict:
    """``over`` merged into a copy of ``base``: mappings merge key by key, anything else replaces
    (the same rule as several ``--config`` files on a LightningCLI command line)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _read_yaml(path: str) -> dict:
    import yaml

    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise StudyError(f"config {path}: expected a mapping, got {type(data).__name__}")
    return data


def stage_config(spec: StudySpec, i: int, row: str, seed: int, run_dir: Path) -> dict:
    """Stage ``i``'s config for one run: the recipe stage, the row's overlays, the seed, and every
    output path (``default_root_dir``, each logger's ``save_dir``) moved into ``run_dir/stage<i>``."""
    cfg = _read_yaml(spec.recipe[i].config)
    for f in spec.rows[row]:
        cfg = deep_merge(cfg, _read_yaml(f))
    stage_dir = str(run_dir / f"stage{i}")
    cfg["seed_everything"] = seed
    trainer = cfg.setdefault("trainer", {})
    trainer["default_root_dir"] = stage_dir
    loggers = trainer.get("logger")
    for lg in (loggers if isinstance(loggers, list) else [loggers] if isinstance(loggers, dict) else []):
        init = lg.setdefault("init_args", {})
        if "save_dir" in init or "WandbLogger" in str(lg.get("class_path", "")):
            init["save_dir"] = stage_dir
        if "WandbLogger" in str(lg.get("class_path", "")):
            init["name"] = f"{spec.name}-{row}-seed{seed}-stage{i}"
    return cfg


def spec_digest(spec: StudySpec, row: str, seed: int) -> str:
    """What a run's result depends on (recipe, overlays and their contents, args, seed), hashed: a
    resumed run must still be the same experiment."""
    h = hashlib.sha256()
    parts = [json.dumps({"recipe": [(s.config, s.args) for s in spec.recipe], "overlays": spec.rows[row],
                         "args": spec.args, "test_args": spec.test_args, "seed": seed})]
    parts += [Path(f).read_text() for f in [s.config for s in spec.recipe] + spec.rows[row]]
    for part in parts:
        h.update(part.encode())
    return h.hexdigest()[:16]


def git_commit(cwd: str | os.PathLike = ".") -> Optional[str]:
    """HEAD's hash, with ``+dirty`` when tracked files differ from it; None outside a git checkout."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd, capture_output=True,
                               text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def best_checkpoint(stage_dir: Path) -> Path:
    """The finished stage's best checkpoint by its ModelCheckpoint monitor (read from ``last.ckpt``),
    else ``last.ckpt``. StudyError when the stage stopped short of its ``total_env_steps`` (a fit
    that got SIGTERM ends cleanly with exit 0: its checkpoint must not pass for a finished stage)."""
    import torch

    lasts = sorted(stage_dir.rglob("last.ckpt"), key=lambda p: p.stat().st_mtime)
    if not lasts:
        raise StudyError(f"{stage_dir}: `gmn fit` wrote no last.ckpt")
    ckpt = torch.load(lasts[-1], map_location="cpu", weights_only=False, mmap=True)
    meta = ckpt.get("gmn") or {}
    steps, total = meta.get("env_steps"), (meta.get("algo") or {}).get("total_env_steps")
    if steps is None or total is None or int(steps) < int(total):
        raise StudyError(f"{lasts[-1]}: the stage stopped at {steps} of {total} env steps; rerun the study to "
                         "continue it from this checkpoint")
    for key, state in (ckpt.get("callbacks") or {}).items():
        if str(key).startswith("ModelCheckpoint") and isinstance(state, dict) and state.get("best_model_path"):
            best = Path(state["best_model_path"])
            if best.is_file():
                return best
    return lasts[-1]


# --------------------------------------------------------------------------- publishing

def publish_run(run_dir: Path, dest: Path) -> None:
    """Copy one finished run's record into ``dest`` (a folder in the repository): ``run.json``, its
    stage configs, ``test_results.md`` and a compact ``test_results.json`` (the per-evaluation-run
    breakdown ``<method>.runs`` dropped; the report reads means, stds, buckets and targets).
    Checkpoints and logs stay behind. Every file is written atomically, ``run.json`` last."""
    from gmn.io import atomic_write_text

    res = json.loads((run_dir / "test_results.json").read_text())
    for method in res.values():
        if isinstance(method, dict):
            method.pop("runs", None)
    atomic_write_text(dest / "test_results.json", json.dumps(res, separators=(",", ":")))
    for f in ["test_results.md", *sorted(p.name for p in run_dir.glob("stage*.yaml")), "run.json"]:
        if (run_dir / f).is_file():
            atomic_write_text(dest / f, (run_dir / f).read_text())


def restore_published(spec: StudySpec, runs: list["RunPlan"], dry: bool = False) -> list[str]:
    """Runs finished in an earlier sitting (possibly on another machine) and published to
    ``spec.publish``: copied back into the study folder, so they count as done and feed the report.
    Only a published run of the same experiment (same spec digest) is taken; the names restored
    (with ``dry``, the names that would be, nothing copied: what ``--dry_run`` shows)."""
    if spec.publish is None:
        return []
    restored = []
    for r in runs:
        src = spec.publish / "runs" / r.row / f"seed{r.seed}"
        if r.done() or not (src / "test_results.json").is_file() or not (src / "run.json").is_file():
            continue
        try:
            info = json.loads((src / "run.json").read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if info.get("status") != "done" or info.get("spec_digest") != spec_digest(spec, r.row, r.seed):
            print(f"gmn study: {src} is not a finished run of this spec (digest {info.get('spec_digest')}); "
                  f"{r.name} runs again", flush=True)
            continue
        if not dry:
            publish_run(src, r.dir)  # the same copy back: test_results.json first, run.json last
        restored.append(r.name)
    return restored


def parse_until(value: Optional[str], now: Optional[float] = None) -> Optional[float]:
    """``--until``: "HH:MM" (the next such local time), an ISO date-time, or "+90m" / "+2h" from now;
    the epoch seconds, or None for no limit."""
    import datetime as dt

    if value in (None, "", "none"):
        return None
    now = time.time() if now is None else now
    v = str(value).strip()
    m = re.fullmatch(r"\+(\d+(?:\.\d+)?)\s*([mh])", v)
    if m:
        return now + float(m.group(1)) * (60 if m.group(2) == "m" else 3600)
    m = re.fullmatch(r"(\d{1,2}):(\d{2})", v)
    if m and int(m.group(1)) < 24 and int(m.group(2)) < 60:
        base = dt.datetime.fromtimestamp(now)
        t = base.replace(hour=int(m.group(1)), minute=int(m.group(2)), second=0, microsecond=0)
        return (t if t.timestamp() > now else t + dt.timedelta(days=1)).timestamp()
    try:
        return dt.datetime.fromisoformat(v).timestamp()
    except ValueError:
        raise StudyError(f"--until {value!r}: expected HH:MM, an ISO date-time (2026-12-22T02:00) or +90m / +2h") from None


def expected_wall(r: "RunPlan", runs: list["RunPlan"]) -> Optional[float]:
    """Seconds a pending run is expected to still take: the mean wall of the finished runs of its row
    (else of all finished runs) less what its earlier attempts spent; None when nothing finished yet."""
    walls = {x.name: float(x.info().get("wall_s") or 0) for x in runs if x.done()}
    same = [w for n, w in walls.items() if n.split("/")[0] == r.row and w]
    pool = same or [w for w in walls.values() if w]
    if not pool:
        return None
    spent = sum(float(v) for v in (r.info().get("attempt_s") or {}).values())
    return max(0.0, sum(pool) / len(pool) - spent)


# --------------------------------------------------------------------------- running

@dataclass
class RunPlan:
    row: str
    seed: int
    dir: Path

    @property
    def name(self) -> str:
        return f"{self.row}/seed{self.seed}"

    @property
    def results(self) -> Path:
        return self.dir / "test_results.json"

    def info(self) -> dict:
        p = self.dir / "run.json"
        try:
            return json.loads(p.read_text()) if p.is_file() else {}
        except (OSError, json.JSONDecodeError):
            return {}

    def done(self) -> bool:
        try:
            return self.results.is_file() and isinstance(json.loads(self.results.read_text()), dict)
        except (OSError, json.JSONDecodeError):
            return False


def stale_runs(spec: StudySpec, runs: list[RunPlan]) -> dict[str, str]:
    """Finished runs whose recorded spec digest is not this spec's (a recipe file, overlay, args or
    seed changed since): {run name: its digest}. Counting them as done would report results of
    another experiment under this one; ``run`` refuses an unfinished one the same way."""
    out = {}
    for r in runs:
        recorded = r.info().get("spec_digest")
        if r.done() and recorded is not None and recorded != spec_digest(spec, r.row, r.seed):
            out[r.name] = recorded
    return out


def plan(spec: StudySpec) -> list[RunPlan]:
    """Seed-major order (every row at the first seed, then the next seed), so a study cut short
    already holds whole tables at its first seeds."""
    return [RunPlan(row, seed, spec.out / row / f"seed{seed}") for seed in spec.seeds for row in spec.rows]


class _Stopped(Exception):
    """The study is stopping (Ctrl-C / SIGTERM): the run ends without recording anything new."""


class _Runner:
    """Runs the pending runs on ``workers`` threads, each driving `gmn` subprocesses."""

    def __init__(self, spec: StudySpec, commit: Optional[str]) -> None:
        self.spec, self.commit = spec, commit
        self.lock = threading.Lock()
        self.procs: set[subprocess.Popen] = set()
        self.stopping = False

    # -- one subprocess, logged and killable ---------------------------------------------------
    def _call(self, argv: list[str], log: Path) -> int:
        env = dict(os.environ)
        if self.spec.threads_per_worker:
            for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
                env[var] = str(self.spec.threads_per_worker)
        with log.open("a") as f:
            f.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} $ {' '.join(argv)}\n")
            f.flush()
            with self.lock:
                if self.stopping:
                    raise _Stopped()
                proc = subprocess.Popen(argv, stdout=f, stderr=subprocess.STDOUT, env=env, start_new_session=True)
                self.procs.add(proc)
            try:
                rc = proc.wait()
            finally:
                with self.lock:
                    self.procs.discard(proc)
        if self.stopping:  # stopped by us: whatever it wrote is resumed, never taken as finished
            raise _Stopped()
        return rc

    def stop(self) -> None:
        with self.lock:
            self.stopping = True
            for p in self.procs:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass

    # -- one run ---------------------------------------------------------------------------------
    def run(self, r: RunPlan) -> dict:
        from gmn.io import atomic_write_text

        spec = self.spec
        r.dir.mkdir(parents=True, exist_ok=True)
        info = r.info()
        digest = spec_digest(spec, r.row, r.seed)
        if info.get("spec_digest") not in (None, digest):
            raise StudyError(f"{r.dir}: started with another recipe, overlays, args or seed (digest "
                             f"{info['spec_digest']} vs {digest} now); move the folder away or give the study a new "
                             "'out' — results of two experiments are not mixed")
        info.update(row=r.row, seed=r.seed, spec_digest=digest, overlays=spec.rows[r.row], status="running")
        info.setdefault("started", time.strftime("%Y-%m-%dT%H:%M:%S"))
        info.setdefault("commits", [])
        if self.commit not in info["commits"]:
            info["commits"].append(self.commit)
        info.setdefault("stages", [])

        def save() -> None:
            atomic_write_text(r.dir / "run.json", json.dumps(info, indent=2))

        save()
        try:
            return self._stages_and_test(r, info, save)
        except _Stopped:
            info["status"] = "interrupted"
            save()
            raise

    def _stages_and_test(self, r: RunPlan, info: dict, save) -> dict:
        import yaml

        from gmn.io import atomic_write_text

        spec, stages = self.spec, info["stages"]
        init_weights = None
        for i, stage in enumerate(spec.recipe):
            if i < len(stages) and stages[i].get("best") and Path(stages[i]["best"]).is_file():
                try:  # finished in an earlier sitting (checked again: its last.ckpt reached the budget)
                    init_weights = str(best_checkpoint(r.dir / f"stage{i}"))
                    continue
                except StudyError:
                    del stages[i:]
                    for later in range(i + 1, len(spec.recipe)):  # trained from this stage's unfinished weights
                        stale = r.dir / f"stage{later}"
                        if stale.exists():
                            stale.rename(r.dir / f"stage{later}.stale-{time.strftime('%Y%m%dT%H%M%S')}")
            cfg = stage_config(spec, i, r.row, r.seed, r.dir)
            if init_weights is not None:
                cfg.setdefault("model", {}).setdefault("algo", {})["init_weights"] = init_weights
            cfg_path = r.dir / f"stage{i}.yaml"
            atomic_write_text(cfg_path, yaml.safe_dump(cfg, sort_keys=False))
            argv = [sys.executable, "-m", "gmn.cli", "fit", "--config", str(cfg_path), *spec.args, *stage.args]
            lasts = sorted((r.dir / f"stage{i}").rglob("last.ckpt"), key=lambda p: p.stat().st_mtime)
            if lasts:
                argv += ["--ckpt_path", str(lasts[-1])]  # cut short in an earlier sitting: continue it
            ts = time.time()
            try:
                rc = self._call(argv, r.dir / f"stage{i}.log")
            finally:  # the stage's wall time over every attempt (a resumed stage's earlier ones included)
                spent = info.setdefault("attempt_s", {})
                spent[str(i)] = round(spent.get(str(i), 0.0) + time.time() - ts, 1)
                save()
            if rc != 0:
                info["status"] = f"failed in stage {i} (exit {rc})"
                save()
                raise StudyError(f"{r.name}: stage {i} (`gmn fit --config {cfg_path}`) exited {rc}; see "
                                 f"{r.dir / f'stage{i}.log'}")
            try:
                init_weights = str(best_checkpoint(r.dir / f"stage{i}"))
            except StudyError:
                info["status"] = f"stage {i} stopped short"
                save()
                raise
            entry = {"config": spec.recipe[i].config, "best": init_weights, "wall_s": info["attempt_s"][str(i)]}
            stages[i:i + 1] = [entry]
            save()
        ts = time.time()
        argv = [sys.executable, "-m", "gmn.cli", "test", "--config", str(r.dir / f"stage{len(spec.recipe) - 1}.yaml"),
                "--ckpt_path", init_weights, "--trainer.logger", "false", "--trainer.default_root_dir", str(r.dir),
                *spec.test_args]
        rc = self._call(argv, r.dir / "test.log")
        if rc != 0 or not r.done():
            info["status"] = f"failed in gmn test (exit {rc})"
            save()
            raise StudyError(f"{r.name}: `gmn test` exited {rc}; see {r.dir / 'test.log'}")
        info.update(status="done", test_wall_s=round(time.time() - ts, 1),
                    wall_s=round(sum(s["wall_s"] for s in stages) + time.time() - ts, 1),
                    finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
        save()
        return info


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt  # SIGTERM ends the study as Ctrl-C does: children stopped, resumable


def _fmt_s(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def progress_line(runs: list[RunPlan], running: int, workers: int, failed: int = 0) -> str:
    """``done/total`` and an ETA: the mean wall of the finished runs × pending runs / workers."""
    done = [r for r in runs if r.done()]
    walls = [float(w) for w in (r.info().get("wall_s") for r in done) if w]
    left = len(runs) - len(done) - failed
    eta = "–" if not walls else _fmt_s(sum(walls) / len(walls) * left / max(1, min(workers, left or 1)))
    return (f"gmn study: {len(done)}/{len(runs)} runs done, {running} running"
            + (f", {failed} failed" if failed else "") + f"; ETA {eta if left else '0m00s'}")


def study(config: str = "configs/studies/ablations.yaml", out: Optional[str] = None, workers: Optional[int] = None,
          dry_run: bool = False, report: bool = True, until: Optional[str] = None,
          rows: Optional[str] = None) -> dict:
    """Run (or resume) a grid of configs × seeds; every run ends with ``gmn test``; then ``gmn report``.

    Args:
        config: the study YAML (docs/studies.md): out, recipe, seeds, rows, args, test_args, workers.
        out: the study folder (overrides the YAML's ``out``).
        workers: runs side by side (overrides the YAML's ``workers``).
        dry_run: print the plan (done / pending per run) and run nothing.
        report: after the grid, render ``gmn report`` of the study folder into ``<out>/report``.
        until: end of this sitting ("HH:MM", an ISO date-time, "+90m"): a run starts only if it is
            expected to finish by then (the mean wall of its row's finished runs); at that time the
            runs still going are stopped, resumable. The next sitting resumes with the same command.
        rows: run only these rows this sitting (comma-separated names from the YAML's ``rows``);
            the others stay as they are, and the report still covers every finished run.
    Returns:
        {"out", "done", "total", "failed": [messages], "report": tables.md path or None}.
    """
    from gmn.io import atomic_write_text

    try:
        spec = load_spec(config)
    except StudyError as e:
        raise SystemExit(f"gmn study: {e}") from None
    if out is not None:
        spec.out = Path(out)
    if workers is not None:
        if workers < 1:
            raise SystemExit(f"gmn study: --workers {workers}: expected an integer >= 1")
        spec.workers = workers
    try:
        deadline = parse_until(until)
    except StudyError as e:
        raise SystemExit(f"gmn study: {e}") from None
    runs = plan(spec)
    only = None
    if rows is not None:
        only = [r.strip() for r in str(rows).split(",") if r.strip()]
        unknown = [r for r in only if r not in spec.rows]
        if not only or unknown:
            raise SystemExit(f"gmn study: --rows {rows!r}: expected comma-separated row names of {spec.path}, "
                             f"some of {list(spec.rows)}" + (f"; unknown: {unknown}" if unknown else ""))
    commit = git_commit()
    stale = stale_runs(spec, runs)
    if dry_run:
        published = set(restore_published(spec, runs, dry=True))  # a new checkout's real run takes these back
        print(f"gmn study {spec.name}: {len(runs)} runs ({len(spec.rows)} rows × {len(spec.seeds)} seeds) in {spec.out}")
        for r in runs:
            state = (f"done with another recipe (digest {stale[r.name]}): a real run refuses it" if r.name in stale
                     else "done" if r.done() else f"done (published in {spec.publish}; taken back on the first run)"
                     if r.name in published else r.info().get("status", "pending"))
            print(f"  {r.name:<28} {state}")
        print(progress_line(runs, 0, spec.workers) + (f"; {len(published)} more published, taken back on the first run"
                                                      if published else "")
              + (f"; {len(stale)} of them with another recipe, refused" if stale else ""))
        done = sum(r.done() and r.name not in stale for r in runs) + len(published)
        return {"out": str(spec.out), "done": done, "total": len(runs), "failed": [], "report": None}

    if stale:
        raise SystemExit(
            f"gmn study: {len(stale)} finished run(s) in {spec.out} were made with another recipe, overlays, args "
            f"or seed ({', '.join(f'{n}: digest {d}' for n, d in stale.items())}; this spec's differ): their results "
            "are not mixed with this spec's. Move that folder away or give the study a new 'out' "
            "(or run the recipe they were made with).")
    spec.out.mkdir(parents=True, exist_ok=True)
    lock = (spec.out / ".study.lock").open("a")
    try:  # one study process per folder: two would train the same pending runs into the same folders
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise SystemExit(f"gmn study: another `gmn study` is running on {spec.out} (it holds {spec.out / '.study.lock'}); "
                         "wait for it or stop it, then run this again") from None
    if not (spec.out / "study.yaml").exists() or not (spec.out / "study.yaml").samefile(spec.path):
        shutil.copyfile(spec.path, spec.out / "study.yaml")
    restored = restore_published(spec, runs)
    if restored:
        print(f"gmn study: {len(restored)} run(s) taken from {spec.publish}: {', '.join(restored)}", flush=True)
    runner = _Runner(spec, commit)
    failed: list[str] = []
    pending = [r for r in runs if not r.done() and (only is None or r.row in only)]

    def status(state: str) -> None:
        atomic_write_text(spec.out / "study.json", json.dumps({
            "name": spec.name, "config": str(spec.path), "commit": commit, "state": state,
            "done": sum(r.done() for r in runs), "total": len(runs), "failed": failed,
            "runs": {r.name: (r.info().get("status") or "pending") for r in runs}}, indent=2))

    def publish(r: Optional[RunPlan]) -> None:
        """The finished run and the study's report, into ``spec.publish`` (to commit as they come).
        A failure is reported and the study goes on: the run itself is safe in the study folder and
        is published again with the next one (or by scripts/publish_study.py)."""
        if spec.publish is None:
            return
        from gmn.eval.report import report as render

        try:
            for x in runs:  # this run, and any finished run an earlier failure left unpublished
                dest = spec.publish / "runs" / x.row / f"seed{x.seed}"
                if x.done() and (x is r or not (dest / "run.json").is_file()):
                    publish_run(x.dir, dest)
            for name in ("study.yaml", "study.json"):
                atomic_write_text(spec.publish / name, (spec.out / name).read_text())
            with contextlib.redirect_stdout(io.StringIO()):  # the log gets one line, not the whole report
                md = render([str(spec.publish / "runs")], out=str(spec.publish),
                            memory_length=spec.report_memory_length)["tables"]
            print(f"gmn study: published {r.name + ' and ' if r else ''}the report to {md}", flush=True)
        except (Exception, SystemExit) as e:  # noqa: BLE001 - a long study must not die on its report
            print(f"gmn study: WARNING: publishing {r.name if r else 'the report'} to {spec.publish} failed "
                  f"({type(e).__name__}: {e}); the study goes on", flush=True)

    def fits(r: RunPlan) -> bool:
        if deadline is None:
            return True
        left = expected_wall(r, runs)
        return time.time() + (left or 0.0) <= deadline

    print(f"gmn study {spec.name}: {len(runs)} runs, {sum(r.done() for r in runs)} already done"
          f"{f', this sitting only rows {only}' if only else ''}, {spec.workers} worker(s)"
          f"{f' × {spec.threads_per_worker} thread(s)' if spec.threads_per_worker else ''}; commit {commit}", flush=True)
    status("running")
    previous = signal.signal(signal.SIGTERM, _interrupt)
    pool = ThreadPoolExecutor(max_workers=spec.workers)
    futures: dict[Future, RunPlan] = {}
    paused = False
    try:
        queue = list(pending)
        while queue or futures:
            while len(futures) < spec.workers:  # the first queued run that fits this sitting
                r = next((q for q in queue if fits(q)), None)
                if r is None:
                    break
                queue.remove(r)
                print(f"gmn study: start {r.name} ({r.dir})", flush=True)
                futures[pool.submit(runner.run, r)] = r
            if not futures:  # nothing left that fits before --until
                paused = True
                break
            if deadline is not None and time.time() >= deadline:
                print(f"gmn study: --until {until} reached; stopping {len(futures)} run(s), resumable", flush=True)
                runner.stop()
                wait(list(futures))
                paused = True
                break
            finished, _ = wait(list(futures), timeout=5.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                r = futures.pop(fut)
                try:
                    info = fut.result()
                    print(f"gmn study: done {r.name} in {_fmt_s(info['wall_s'])}", flush=True)
                    status("running")
                    publish(r)
                except _Stopped:
                    continue
                except StudyError as e:
                    failed.append(str(e))
                    print(f"gmn study: FAILED {e}", flush=True)
                print(progress_line(runs, len(futures), spec.workers, len(failed)), flush=True)
                status("running")
    except KeyboardInterrupt:
        runner.stop()
        pool.shutdown(wait=True, cancel_futures=True)
        status("interrupted")
        raise SystemExit(f"gmn study: interrupted; {sum(r.done() for r in runs)}/{len(runs)} runs done. Run the same "
                         "command again to resume (a stage cut short continues from its last.ckpt).") from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        pool.shutdown(wait=False)
        lock.close()  # releases the folder lock
    left = [r.name for r in runs if not r.done()]
    status("failed" if failed else "paused" if left else "done")
    if left and not failed:
        why = f"--until {until}" if paused else f"--rows {rows}"
        print(f"gmn study: sitting over ({why}); {len(runs) - len(left)}/{len(runs)} runs done, "
              f"{len(left)} left. Run the study again to resume.", flush=True)
    if spec.publish is not None and any((spec.publish / "runs").glob("*/seed*/test_results.json")):
        publish(None)  # study.json's final state, and the report of every published run
    tables = None
    if report and any(r.done() for r in runs):
        from gmn.eval.report import report as render

        tables = render([str(spec.out)], out=str(spec.out / "report"), memory_length=spec.report_memory_length)["tables"]
    result = {"out": str(spec.out), "done": sum(r.done() for r in runs), "total": len(runs), "failed": failed,
              "report": tables}
    if failed:
        raise SystemExit("gmn study: " + f"{len(failed)} run(s) failed (the others are kept; rerun to retry):\n  "
                         + "\n  ".join(failed))
    return result
