"""Trajectory pictures and videos (paper Fig. 3): where the agent went, and what it saw.

One PNG per episode: the top-down map with the agent's path (target instances red, the target's
most related categories green by prior weight; ``gmn.envs.topdown.draw_topdown``), the target's
row of the affinity prior as a heatmap beside it, and first-person frames sampled along the path
below. One MP4 per episode (OpenCV, ``mp4v``): per step the map with the path so far, the current
first-person frame and the heatmap; the last frame is held for ``hold`` frames.

Trajectories are recorded with ``gmn.eval.runner.run_episodes(..., on_step=...)`` on the fixed
evaluation episodes, so a picture shows an episode that is also counted in ``test_results.json``.

    gmn trajectories --ckpt runs/quickstart/.../last.ckpt --out runs/trajectories --episodes 4
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Optional, Sequence

import cv2
import gymnasium as gym
import numpy as np

from gmn.observation import ACTIONS

PANEL = 300  # first-person frame side (px), as stored in images.hdf5
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass
class Trajectory:
    """The states an episode visited, the action taken before each, and its final info."""

    episode: dict
    states: list[str] = field(default_factory=list)  # state keys, start first
    actions: list[int | None] = field(default_factory=list)  # actions[t] led to states[t]; None at the start
    info: dict = field(default_factory=dict)  # final info: success, path_length, shortest_path_length, ...


class _ActionInInfo(gym.Wrapper):
    """Adds the action just taken to ``info`` so the ``on_step`` callback can caption it."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, dict(info, action=int(action))


def record_trajectories(policy, env_kwargs: dict, episodes: Sequence[dict], greedy: bool = True, seed: int = 0,
                        device="cpu", num_envs: int = 1) -> list[Trajectory]:
    """Play ``episodes`` with ``policy`` (None: the random agent) and return their trajectories."""
    from gmn.eval.runner import run_episodes
    import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)

    trajs = [Trajectory(episode=dict(e)) for e in episodes]

    def on_step(i: int, obs: dict, info: dict) -> None:
        trajs[i].states.append(info["state"])
        trajs[i].actions.append(info.get("action"))  # absent on the reset info: the start

    def make_env():
        return _ActionInInfo(gym.make("gmn/ObjectNav-v0", disable_env_checker=True, **env_kwargs))

    if policy is not None:
        policy.eval()
    results = run_episodes(make_env, list(episodes), policy, greedy=greedy, num_envs=num_envs, seed=seed,
                           device=device, on_step=on_step)
    for r in results:
        trajs[r["episode_index"]].info = r
    return trajs


# --------------------------------------------------------------------------- panels

def relation_row(categories: Sequence[str], A: np.ndarray, target: str) -> list[tuple[str, float]]:
    """(category, A[target, j]) for every other category, most related first."""
    i = list(categories).index(target)
    pairs = [(c, float(A[i, j])) for j, c in enumerate(categories) if j != i]
    return sorted(pairs, key=lambda p: -p[1])


def related_weights(categories: Sequence[str], A: np.ndarray, target: str, top: int = 5) -> dict[str, float]:
    """The ``top`` most related categories and their prior weights (drawn green on the map)."""
    return dict(relation_row(categories, A, target)[:top])


def heatmap_panel(categories: Sequence[str], A: np.ndarray, target: str, height: int, width: int = 230) -> np.ndarray:
    """The target's prior row as a labelled heatmap column, (height, width, 3) uint8 RGB."""
    row = relation_row(categories, A, target)
    img = np.full((height, width, 3), 255, np.uint8)
    cv2.putText(img, f"A[{target}, :]", (6, 18), FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    top, cell = 28, max(8, min(18, (height - 34) // max(1, len(row))))
    values = np.array([v for _, v in row], dtype=np.float32)
    colours = cv2.applyColorMap(np.clip(values * 255, 0, 255).astype(np.uint8).reshape(-1, 1), cv2.COLORMAP_VIRIDIS)
    colours = colours[:, 0, ::-1]  # BGR -> RGB
    for k, (name, v) in enumerate(row):
        y = top + k * cell
        if y + cell > height:
            break
        cv2.rectangle(img, (6, y), (46, y + cell - 2), tuple(int(c) for c in colours[k]), -1)
        cv2.putText(img, f"{v:.2f}", (10, y + cell - 5), FONT, 0.32, (255, 255, 255) if v < 0.6 else (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, name, (52, y + cell - 5), FONT, 0.36, (20, 20, 20), 1, cv2.LINE_AA)
    return img


def _fit(img: np.ndarray, height: int | None = None, width: int | None = None) -> np.ndarray:
    """Resize keeping the aspect ratio to the given height (or width)."""
    h, w = img.shape[:2]
    s = height / h if height is not None else width / w
    return cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def _pad(img: np.ndarray, height: int, width: int) -> np.ndarray:
    out = np.full((height, width, 3), 255, np.uint8)
    h, w = min(height, img.shape[0]), min(width, img.shape[1])
    out[:h, :w] = img[:h, :w]
    return out


def _caption(img: np.ndarray, text: str, colour=(0, 0, 0)) -> np.ndarray:
    bar = np.full((22, img.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (4, 16), FONT, 0.45, colour, 1, cv2.LINE_AA)
    return np.concatenate([bar, img], 0)


class EpisodeRenderer:
    """Draws one trajectory's panels from the scene folder (map, prior heatmap, first-person frames)."""

    def __init__(self, data_dir: str | os.PathLike, traj: Trajectory, categories: Sequence[str], A: np.ndarray,
                 vocabulary: str = "ai2thor", related_top: int = 5):
        from gmn.envs.offline import OfflineScene

        self.traj = traj
        self.scene_dir = Path(data_dir) / traj.episode["scene"]
        self.scene = OfflineScene(self.scene_dir, vocabulary)
        self.target = traj.episode["target"]
        self.related = related_weights(categories, A, self.target, related_top)
        self.categories, self.A = list(categories), A
        if not self.scene.has_images:
            warnings.warn(f"{self.scene_dir}: no images.hdf5, first-person panels show a placeholder "
                          "(generate the data with images, `gmn data synth` default)")

    def topdown(self, upto: int | None = None) -> np.ndarray:
        from gmn.envs.topdown import draw_topdown

        path = self.traj.states if upto is None else self.traj.states[:upto + 1]
        return draw_topdown(str(self.scene_dir), target=self.target, related=self.related, path=path)

    def frame(self, t: int) -> np.ndarray:
        state = self.traj.states[t]
        if self.scene.has_images:
            img = np.ascontiguousarray(self.scene.image(state))
            return img if img.shape[:2] == (PANEL, PANEL) else cv2.resize(img, (PANEL, PANEL))
        img = np.full((PANEL, PANEL, 3), 200, np.uint8)
        cv2.putText(img, "no images.hdf5", (60, PANEL // 2), FONT, 0.6, (60, 60, 60), 1, cv2.LINE_AA)
        return img

    def label(self, t: int) -> str:
        a = self.traj.actions[t] if t < len(self.traj.actions) else None
        return f"t={t} {'start' if a is None else ACTIONS[a]}"

    def outcome(self) -> str:
        i = self.traj.info
        if not i:
            return "unfinished"
        return (f"{'SUCCESS' if i.get('success') else 'FAIL'}  P={i.get('path_length')} L={i.get('shortest_path_length')}")

    def title(self) -> str:
        e = self.traj.episode
        return f"{e['scene']} ({self.scene.room_type or '?'})  target: {self.target}  {self.outcome()}"


def episode_picture(r: EpisodeRenderer, frames: int = 6, height: int = 420, cols: int = 3) -> np.ndarray:
    """Paper Fig. 3 layout: [map | prior heatmap] over first-person frames along the path (``cols`` per
    row, full size so their captions stay readable). RGB uint8."""
    top = _fit(r.topdown(), height=height)
    heat = heatmap_panel(r.categories, r.A, r.target, height)
    upper = np.concatenate([top, heat], 1)
    n = len(r.traj.states)
    idx = sorted(set(np.linspace(0, n - 1, num=min(frames, n)).round().astype(int).tolist()))
    tiles = [_caption(r.frame(t), r.label(t)) for t in idx]
    tiles += [np.full_like(tiles[0], 255)] * (-len(tiles) % cols)  # complete the last row
    grid = np.concatenate([np.concatenate(tiles[i:i + cols], 1) for i in range(0, len(tiles), cols)], 0)
    width = max(upper.shape[1], grid.shape[1])
    body = np.concatenate([_pad(upper, upper.shape[0], width), _pad(grid, grid.shape[0], width)], 0)
    ok = r.traj.info.get("success")
    return _caption(body, r.title(), (0, 120, 0) if ok else (170, 0, 0))


def _write_png(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    os.replace(tmp, path)


def episode_video(r: EpisodeRenderer, out_mp4: str | os.PathLike, fps: int = 4, hold: int | None = None,
                  height: int = 360) -> int:
    """Write the per-step MP4; returns the number of frames written (states + hold)."""
    out_mp4 = Path(out_mp4)
    out_mp4.parent.mkdir(parents=True, exist_ok=True)
    hold = fps if hold is None else int(hold)
    heat = heatmap_panel(r.categories, r.A, r.target, height + 22)
    first_map = _fit(r.topdown(0), height=height)
    map_w = first_map.shape[1]
    width = map_w + height + heat.shape[1]
    width += width % 2  # mp4v wants even dimensions
    size = (width, height + 22 + 22)
    tmp = out_mp4.with_name(f".{out_mp4.stem}.tmp.mp4")
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
    if not writer.isOpened():
        raise OSError(f"OpenCV cannot open an mp4v VideoWriter for {out_mp4} (is the OpenCV build without video I/O?)")
    count = 0
    try:
        for t in range(len(r.traj.states)):
            m = _caption(_pad(_fit(r.topdown(t), height=height), height, map_w), r.label(t))
            f = _caption(_fit(r.frame(t), height=height), "first-person view")
            body = np.concatenate([m, f, heat], 1)
            last = t == len(r.traj.states) - 1
            frame = _pad(_caption(body, r.title() if last else f"{r.traj.episode['scene']}  target: {r.target}"),
                         size[1], size[0])
            bgr = cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)
            for _ in range(1 + (hold if last else 0)):
                writer.write(bgr)
                count += 1
    finally:
        writer.release()
    os.replace(tmp, out_mp4)
    return count


def render_trajectories(trajs: Sequence[Trajectory], data_dir: str | os.PathLike, out: str | os.PathLike,
                        model_config: dict, video: bool = True, fps: int = 4, frames: int = 6) -> list[dict]:
    """PNG (and MP4) per trajectory under ``out``; returns one record per episode with the file paths."""
    from gmn.eval.figures import run_prior

    categories, A = run_prior(model_config)
    out = Path(out)
    records = []
    for k, tr in enumerate(trajs):
        r = EpisodeRenderer(data_dir, tr, categories, A, model_config.get("vocabulary", "ai2thor"))
        stem = f"trajectory_{k:03d}_{tr.episode['scene']}_{tr.episode['target']}"
        png = out / f"{stem}.png"
        _write_png(png, episode_picture(r, frames=frames))
        rec = {"episode": tr.episode, "png": str(png), "success": bool(tr.info.get("success")),
               "path_length": tr.info.get("path_length"), "shortest_path_length": tr.info.get("shortest_path_length"),
               "states": tr.states}
        if video:
            mp4 = out / f"{stem}.mp4"
            rec["mp4"], rec["frames"] = str(mp4), episode_video(r, mp4, fps=fps)
        r.scene.close()
        records.append(rec)
    return records


def log_to_wandb(records: Sequence[dict], fps: int = 4, limit: int = 4, prefix: str = "trajectories") -> bool:
    """Log up to ``limit`` pictures and videos to the active W&B run; False when none is active."""
    try:
        import wandb
    except ImportError:
        return False
    if wandb.run is None:
        return False
    sample = list(records)[:limit]
    caption = lambda r: f"{r['episode']['scene']} {r['episode']['target']} {'success' if r['success'] else 'fail'}"  # noqa: E731
    payload = {f"{prefix}/pictures": [wandb.Image(r["png"], caption=caption(r)) for r in sample]}
    videos = [wandb.Video(r["mp4"], fps=fps, format="mp4", caption=caption(r)) for r in sample if r.get("mp4")]
    if videos:
        payload[f"{prefix}/videos"] = videos
    wandb.log(payload)
    return True


def trajectories(
    ckpt: str,
    out: str = "runs/trajectories",
    data_dir: Optional[str] = None,
    episodes: int = 4,
    split: str = "test",
    greedy: bool = True,
    seed: int = 0,
    video: bool = True,
    fps: int = 4,
    wandb_project: Optional[str] = None,
) -> list[dict]:
    """Play fixed evaluation episodes with a checkpoint and draw them (paper Fig. 3): PNG + MP4 each.

    Args:
        ckpt: a gmn checkpoint (its config rebuilds the policy).
        out: folder for trajectory_*.png / .mp4 and trajectories.json (the visited states).
        data_dir: offline scenes; default: the checkpoint's env.data_dir.
        episodes: how many episodes, taken round-robin over room types from the fixed list.
        split: 'test' or 'val' episode list.
        greedy: argmax actions (False: sample, seeded).
        seed: sampling seed.
        video: also write one MP4 per episode.
        fps: video frame rate.
        wandb_project: start an offline W&B run in this project and log a sample (else: log only if a
            W&B run is already active).
    """
    from gmn.envs.config import EnvConfig, eval_env_kwargs
    from gmn.eval.config import EvalConfig
    from gmn.eval.evaluate import fixed_episodes, interleave
    from gmn.io import atomic_write_text
    from gmn.models.checkpoint import load_policy_from_checkpoint

    if not Path(ckpt).is_file():
        raise SystemExit(f"gmn trajectories: checkpoint {ckpt!r} not found")
    if episodes < 1:
        raise SystemExit(f"gmn trajectories: episodes must be >= 1, got {episodes}")
    try:
        policy, meta = load_policy_from_checkpoint(ckpt)
    except (ValueError, KeyError, RuntimeError) as e:
        raise SystemExit(f"gmn trajectories: cannot load {ckpt}: {e}") from None
    saved_env, mc = meta.get("env", {}), meta["model_config"]
    data_dir = data_dir or saved_env.get("data_dir")
    if not data_dir or not Path(data_dir).is_dir():
        raise SystemExit(f"gmn trajectories: data_dir {data_dir!r} does not exist (pass --data_dir)")
    # The run's own env and evaluation settings (defaults where the checkpoint has none).
    env = EnvConfig(**{**_known_fields(EnvConfig, saved_env), "data_dir": data_dir})
    ev = EvalConfig(**_known_fields(EvalConfig, meta.get("evaluation", {})))
    eps = interleave(fixed_episodes(data_dir, split, ev.test_episodes_per_room_type, ev.episode_seed,
                                    policy.config.vocabulary), episodes)
    kwargs = eval_env_kwargs(env, split, policy.config.vocabulary)
    trajs = record_trajectories(policy, kwargs, eps, greedy=greedy, seed=seed)
    records = render_trajectories(trajs, data_dir, out, mc, video=video, fps=fps)
    atomic_write_text(Path(out) / "trajectories.json", json.dumps({"checkpoint": ckpt, "records": records}, indent=2))
    if wandb_project:
        import wandb

        wandb.init(project=wandb_project, mode="offline", dir=out, job_type="trajectories")
    logged = log_to_wandb(records, fps=fps)
    if wandb_project:
        import wandb

        wandb.finish()
    for rec in records:
        print(f"{'ok  ' if rec['success'] else 'fail'} P={rec['path_length']:>3} L={rec['shortest_path_length']:>3}  "
              f"{rec['png']}" + (f"  {rec['mp4']} ({rec['frames']} frames)" if rec.get("mp4") else ""))
    if logged:
        print("logged a sample to W&B")
    return records


def _known_fields(cls, saved: dict) -> dict:
    """The entries of a checkpoint's saved config group that ``cls`` (still) has."""
    names = {f.name for f in fields(cls)}
    return {k: v for k, v in saved.items() if k in names}
