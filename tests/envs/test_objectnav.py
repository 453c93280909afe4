"""gmn/ObjectNav-v0: gymnasium API, docs/task.md's rewards, success, step limits, sampling, vector envs."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gmn  # noqa: F401  (registers gmn/ObjectNav-v0)
from gmn.envs.episodes import candidate_starts
from gmn.envs.objectnav import ObjectNavEnv
from gmn.observation import ACTIONS, DONE, observation_spec
from tiny_scene import ISOLATED, key

MOVE, LEFT, RIGHT, UP, DOWN = range(5)


def make(root, **kw) -> ObjectNavEnv:
    return gym.make("gmn/ObjectNav-v0", data_dir=str(root), disable_env_checker=True, **kw).unwrapped


def start_at(env, scene="FloorPlan1", target="Fridge", start="0.50|0.50|0|0"):
    return env.reset(seed=0, options={"episode": {"scene": scene, "target": target, "start": start}})


def test_check_env_and_observation_contract(thor_root):
    env = make(thor_root, split="train")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded feature Boxes warn by design
        check_env(env)
    obs, info = env.reset(seed=1)
    for name, (shape, dtype) in observation_spec(22).items():
        assert np.asarray(obs[name]).shape == shape and np.asarray(obs[name]).dtype == dtype, name
    assert obs in env.observation_space
    assert env.action_space.n == len(ACTIONS) == 6
    for k in ("state", "scene", "room_type", "target_name", "shortest_path_length", "success", "path_length", "episode_id"):
        assert k in info
    assert info["path_length"] == 0 and info["success"] is False


def test_registered_make(thor_root):
    env = gym.make("gmn/ObjectNav-v0", data_dir=str(thor_root), split="val")
    obs, info = env.reset(seed=0)
    assert info["scene"] == "FloorPlan21"
    env.close()


def test_rewards_exactly_as_specified(thor_root):
    env = make(thor_root, split="train")
    start_at(env)
    _, r, term, trunc, info = env.step(MOVE)  # 0.50|0.50 -> 0.50|0.75, a real move
    assert r == pytest.approx(-0.01 + 0.01) and not term and not trunc and info["last_action_success"]
    _, r, *_ = env.step(RIGHT)
    assert r == pytest.approx(-0.01)
    _, r, *_ = env.step(LEFT)
    _, r, _, _, info = env.step(MOVE)  # 0.50|0.75 facing +z: end of the grid, the move fails
    assert r == pytest.approx(-0.01) and not info["last_action_success"]
    _, r, term, trunc, info = env.step(DONE)  # Fridge visible at 0.50|0.75|0|0
    assert r == 5.0 and term and not trunc and info["success"]
    assert info["path_length"] == 5 and info["shortest_path_length"] == 2  # 5 actions; shortest: MoveAhead, Done


def test_done_without_target_fails(thor_root):
    env = make(thor_root, split="train")
    start_at(env, start="0.50|0.50|0|0")
    _, r, term, _, info = env.step(DONE)
    assert term and not info["success"] and r == pytest.approx(-0.01)


def test_success_needs_visible_map_not_distance(thor_root):
    env = make(thor_root, split="train")
    # 0.50|0.75 facing away from the Fridge (180): close by, but not in view -> failure.
    start_at(env, start="0.50|0.75|180|0")
    *_, info = env.step(DONE)
    assert not info["success"]
    # 0.50|0.00 facing 225 sees the second Sink instance: any instance counts.
    start_at(env, target="Sink", start="0.50|0.00|225|0")
    *_, info = env.step(DONE)
    assert info["success"]
    # the first Sink instance only with the camera looking down
    start_at(env, target="Sink", start="0.00|0.00|180|0")
    env.step(DOWN)
    *_, info = env.step(DONE)
    assert info["success"]


def test_failed_actions_leave_state(thor_root):
    env = make(thor_root, split="train")
    start_at(env, start="0.25|0.25|0|0")
    *_, info = env.step(UP)  # LookUp at horizon 0
    assert info["state"] == "0.25|0.25|0|0" and not info["last_action_success"]
    *_, info = env.step(MOVE)  # the wall at (0.25, 0.50)
    assert info["state"] == "0.25|0.25|0|0"
    env.step(DOWN)
    *_, info = env.step(DOWN)  # LookDown at 30
    assert info["state"] == "0.25|0.25|0|30"


def test_step_limits(thor_root):
    env = make(thor_root, split="train")
    start_at(env)
    for t in range(30):
        _, _, term, trunc, info = env.step(RIGHT)
        assert not term and trunc == (t == 29)
    assert info["path_length"] == 30 and info["max_steps"] == 30
    with pytest.raises(RuntimeError, match="reset"):
        env.step(RIGHT)
    assert make(thor_root, split="test").reset(seed=0)[1]["max_steps"] == 100
    living = make(thor_root, split="train", scenes=["FloorPlan201"])
    assert living.reset(seed=0)[1]["max_steps"] == 30
    assert make(thor_root, split="val", scenes=["FloorPlan201"]).reset(seed=0)[1]["max_steps"] == 200
    assert make(thor_root, split="val", max_steps=7).reset(seed=0)[1]["max_steps"] == 7


def test_random_starts_and_targets(thor_root):
    env = make(thor_root, split="train")
    seen_targets, seen_rot = set(), set()
    for i in range(60):
        _, info = env.reset(seed=i)
        state = info["state"]
        assert state.endswith("|0")  # horizon 0
        assert not state.startswith(f"{ISOLATED[0]:0.2f}|{ISOLATED[1]:0.2f}")  # reachable only
        assert info["shortest_path_length"] >= 2
        if info["scene"] == "FloorPlan201":
            assert info["target_name"] in ("Television", "Laptop")  # living-room targets only
        else:
            assert info["target_name"] in ("Fridge", "Sink")  # Microwave never visible, Mug not in the vocabulary
        seen_targets.add(info["target_name"])
        seen_rot.add(int(state.split("|")[2]))
    assert seen_targets == {"Fridge", "Sink", "Television", "Laptop"} and len(seen_rot) >= 6
    a, b = env.reset(seed=5)[1], env.reset(seed=5)[1]
    assert a == b  # seeded resets are reproducible


def test_curriculum_start_max_distance(thor_root):
    env = make(thor_root, split="train", scenes=["FloorPlan1"])
    env.start_max_distance = 2  # actions, so L <= 3 nodes
    lengths = [env.reset(seed=i)[1]["shortest_path_length"] for i in range(30)]
    assert max(lengths) <= 3 and min(lengths) >= 2 and len(set(lengths)) == 2
    env.start_max_distance = None
    assert max(env.reset(seed=i)[1]["shortest_path_length"] for i in range(30)) > 3
    scene = env.scenes["FloorPlan1"]
    nearest = candidate_starts(scene, "Fridge", max_distance=0)  # nothing that close: the nearest ones
    assert nearest.size and np.all(scene.distances("Fridge")[nearest] == 1)


def test_shaping_reward(thor_root):
    env = make(thor_root, split="train", shaping_coef=0.5)
    start_at(env, start="0.50|0.25|0|0")  # L = 3 (two moves, then Done)
    _, r, *_ = env.step(MOVE)  # one node closer
    assert r == pytest.approx(-0.01 + 0.01 + 0.5)
    _, r, *_ = env.step(RIGHT)  # one node farther (would have to turn back)
    assert r == pytest.approx(-0.01 - 0.5)


def test_collision_penalty_costs_only_moves_that_change_nothing(thor_root):
    env = make(thor_root, split="train", collision_penalty=0.2)
    start_at(env)
    _, r, *_ = env.step(MOVE)  # 0.50|0.50 -> 0.50|0.75: moved, no penalty
    assert r == pytest.approx(-0.01 + 0.01)
    _, r, *_ = env.step(RIGHT)  # a turn changes the state
    assert r == pytest.approx(-0.01)
    env.step(LEFT)
    _, r, _, _, info = env.step(MOVE)  # end of the grid: blocked
    assert r == pytest.approx(-0.01 - 0.2) and not info["last_action_success"]
    _, r, term, _, info = env.step(DONE)  # Done is never a collision
    assert r == 5.0 and term and info["success"]
    with pytest.raises(ValueError, match="collision_penalty"):
        make(thor_root, split="train", collision_penalty=-0.1)


def test_collision_penalty_reaches_the_training_envs_only():
    from gmn.envs.config import EnvConfig, eval_env_kwargs, train_env_kwargs

    cfg = EnvConfig(collision_penalty=0.1)
    assert train_env_kwargs(cfg, "ai2thor")["collision_penalty"] == 0.1
    assert "collision_penalty" not in eval_env_kwargs(cfg, "val", "ai2thor")
    with pytest.raises(ValueError, match="env.collision_penalty"):
        EnvConfig(collision_penalty=-1.0)


def test_fixed_episode_list_in_order(thor_root):
    eps = [
        {"id": "a", "scene": "FloorPlan22", "target": "Fridge", "start": "0.00|0.00|0|0"},
        {"id": "b", "scene": "FloorPlan22", "target": "Sink", "start": "0.50|0.75|90|0"},
    ]
    env = make(thor_root, split="test", episodes=eps)
    ids = [env.reset()[1]["episode_id"] for _ in range(3)]
    assert ids == ["a", "b", "a"]
    assert env.reset(seed=3)[1]["episode_id"] == "a"
    with pytest.raises(ValueError, match="unreachable"):
        env.reset(options={"episode": {"scene": "FloorPlan22", "target": "Fridge", "start": key(*ISOLATED, 0, 0)}})


def test_bad_inputs(thor_root):
    with pytest.raises(ValueError, match="split"):
        make(thor_root, split="training")
    with pytest.raises(ValueError, match="no scenes"):
        make(thor_root, split="train", room_types=["bathroom"])
    env = make(thor_root, split="train")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(6)
    with pytest.raises(ValueError, match="action"):
        env.step(1.5)


def test_render_and_pickle(thor_root):
    env = make(thor_root, split="train", scenes=["FloorPlan1"], render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (8, 8, 3)  # images.hdf5
    env2 = make(thor_root, split="val", render_mode="rgb_array")
    env2.reset(seed=0)
    frame = env2.render()  # no images.hdf5: top-down map
    assert frame.ndim == 3 and frame.dtype == np.uint8
    clone = pickle.loads(pickle.dumps(env))
    obs, _ = clone.reset(seed=0)
    np.testing.assert_array_equal(obs["resnet"], env.reset(seed=0)[0]["resnet"])


def test_async_vector_env_shared_memory(thor_root):
    def fn():
        # A spawned worker has not imported gmn: the "module:id" form imports it (and registers the id).
        return gym.make("gmn:gmn/ObjectNav-v0", data_dir=str(thor_root), split="train", disable_env_checker=True)

    envs = gym.vector.AsyncVectorEnv([fn, fn], shared_memory=True, context="spawn")  # spawn: what gmn.rl.vec_env uses; everything is pickled
    try:
        obs, info = envs.reset(seed=0)
        assert obs["resnet"].shape == (2, 512, 7, 7) and obs["target"].shape == (2,)
        for _ in range(40):
            obs, r, term, trunc, info = envs.step(envs.action_space.sample())
        assert r.shape == (2,) and obs["det_scores"].shape == (2, 22)
        envs.set_attr("start_max_distance", 1)
        _, info = envs.reset(seed=1)
        assert np.all(info["shortest_path_length"] == 2)
    finally:
        envs.close()
