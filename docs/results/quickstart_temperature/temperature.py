"""Probe: a sampling temperature at inference (logits / tau), the 192 val episodes, the shipped recipe's five seeds.

The actor's weight and bias divided by tau are the logits divided by tau (to float rounding). One thread.
usage: python docs/results/quickstart_temperature/temperature.py 1,0.8,0.6,0.5,0.4,0.3 CKPT... > probe.jsonl
       DONE_OFFSETS=-0.5,-1 python ... (each temperature also with these Done-logit offsets, added before the division)"""
import json, os, sys, time, torch
from gmn.models.checkpoint import load_policy_from_checkpoint
from gmn.envs.config import EnvConfig, eval_env_kwargs
from gmn.eval.evaluate import evaluate_split, failure_counts
from gmn.observation import DONE
torch.set_num_threads(1)
temps = [float(x) for x in sys.argv[1].split(",")]
env = EnvConfig(data_dir="data/quickstart")
runs = int(os.environ.get("RUNS", "3"))
offsets = [float(x) for x in os.environ.get("DONE_OFFSETS", "0").split(",")]
for ck in sys.argv[2:]:
    policy, _ = load_policy_from_checkpoint(ck)
    w0, b0 = policy.actor.weight.data.clone(), policy.actor.bias.data.clone()
    kw = eval_env_kwargs(env, "val", policy.config.vocabulary)
    for tau, off in [(t, o) for t in temps for o in offsets]:
        b = b0.clone(); b[DONE] += off
        policy.actor.weight.data = w0 / tau; policy.actor.bias.data = b / tau
        srs, wd, spls, t0 = [], [], [], time.time()
        for r in range(runs):
            s = evaluate_split(policy, kw, env.data_dir, "val", 48, False, 8, 0, "cpu", run_seed=r)
            f = failure_counts(s.pop("episodes"))
            srs.append(s["overall"]["ALL"]["SR"]); wd.append(f["wrong_done"]); spls.append(s["overall"]["ALL"]["SPL"])
        print(json.dumps({"ckpt": ck, "tau": tau, **({"offset": off} if off else {}), "SR": srs, "SPL": spls, "wrong_done": wd, "s": round(time.time() - t0, 1)}), flush=True)
