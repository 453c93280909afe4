# Copies each run's val files and in-training val curves into docs/results/quickstart_model_levers (run from /work/main).
import csv, glob, shutil, sys
from pathlib import Path
R = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results/quickstart_model_levers")
out = []
for arm in ("wide", "dist", "dist2"):
    for sd in sorted(glob.glob(f"runs/s35/{arm}/seed*")):
        s = sd.split("seed")[-1]
        for stage, name in (("dagger", f"{arm}_seed{s}_dagger_val192.md"), ("finetune", f"{arm}_seed{s}_val192.md")):
            v = sorted(glob.glob(f"{sd}/{stage}/csv/version_1/val_results.md"))
            if v:
                shutil.copy(v[0], R / name)
            m = glob.glob(f"{sd}/{stage}/csv/version_0/metrics.csv")
            if m:
                for r in csv.DictReader(open(m[0])):
                    if r.get("val/SR"):
                        out.append({"arm": arm, "seed": s, "stage": stage, "env_steps": (int(r["step"]) + 1) * 256,
                                    "val_SR": r["val/SR"], "val_SR_greedy": r.get("val/SR_greedy", "")})
with open(R / "val_curves.csv", "w", newline="") as f:
    w = csv.DictWriter(f, ["arm", "seed", "stage", "env_steps", "val_SR", "val_SR_greedy"]); w.writeheader(); w.writerows(out)
print(len(out), "validation points")
