"""Probe: a Done-logit offset at inference, on the val episodes (192), for the shipped recipe's 5 seeds."""
import glob, sys, json, torch
from gmn.models.checkpoint import load_policy_from_checkpoint
from gmn.envs.config import EnvConfig, eval_env_kwargs
from gmn.eval.evaluate import evaluate_split, failure_counts
from gmn.observation import DONE
torch.set_num_threads(1)
offsets = [float(x) for x in sys.argv[1].split(",")]
ckpts = sys.argv[2:]
env = EnvConfig(data_dir="data/quickstart")
out = []
for ck in ckpts:
    policy, _ = load_policy_from_checkpoint(ck)
    b0 = policy.actor.bias.data[DONE].item()
    kw = eval_env_kwargs(env, "val", policy.config.vocabulary)
    for off in offsets:
        policy.actor.bias.data[DONE] = b0 + off
        row = {"ckpt": ck, "offset": off}
        import os
        modes = {'greedy': (True, 1), 'sampled': (False, 3)}
        for greedy, runs in [modes[m] for m in os.environ.get('MODES', 'greedy,sampled').split(',')]:
            srs, wd, spls = [], [], []
            for r in range(runs):
                s = evaluate_split(policy, kw, env.data_dir, "val", 48, greedy, 8, 0, "cpu", run_seed=r)
                f = failure_counts(s.pop("episodes"))
                srs.append(s["overall"]["ALL"]["SR"]); wd.append(f["wrong_done"]); spls.append(s["overall"]["ALL"]["SPL"])
            row["greedy" if greedy else "sampled"] = (sum(srs) / len(srs), sum(wd) / len(wd), sum(spls) / len(spls))
        print(json.dumps(row), flush=True); out.append(row)
