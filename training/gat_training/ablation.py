"""The ablation study: train each step of a plan (configs/ablation.yaml) on a short schedule (the
same iteration count for every step, with a wall-clock cap), evaluate on AED-sim, collect
``results.json`` and plot it. Resumable: a step whose ``result.json`` exists is not run again."""
from __future__ import annotations

import copy
import json
import logging
from pathlib import Path

import yaml

from .train import evaluate_model, load_checkpoint, load_config, load_cropset, train

log = logging.getLogger("gat_training.ablation")


def _apply(cfg: dict, overrides: dict) -> dict:
    cfg = copy.deepcopy(cfg)
    for key, val in overrides.items():
        node = cfg
        *path, last = key.split(".")
        for p in path:
            node = node.setdefault(p, {})
        node[last] = val
    return cfg


def _metrics(r: dict) -> dict:
    return {"miou": r["miou"], "f1": r["f1"], "acc": r["acc"],
            "per_class_iou": [c["iou"] for c in r["per_class"]]}


def run_ablation(plan_path: str | Path, out_dir: str | Path, train_dir: str, val_dir: str, eval_dir: str,
                 only: list[str] | None = None, threads: int = 2, progress: bool = True) -> Path:
    plan_path = Path(plan_path)
    plan = yaml.safe_load(plan_path.read_text())
    base = load_config(plan_path.parent / plan["base"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    train_data = val_data = eval_data = None
    results = []
    for step in plan["steps"]:
        name, run = step["name"], step["run"]
        rdir = out / run
        res_file = out / f"{name}.json"
        if only and name not in only:
            if res_file.exists():
                results.append(json.loads(res_file.read_text()))
            continue
        if res_file.exists():
            log.info("ablation step %s: done before (%s)", name, res_file)
            results.append(json.loads(res_file.read_text()))
            continue
        cfg = _apply(base, step.get("set", {}))
        # the same number of iterations for every step (a fair comparison on a shared machine),
        # with a wall-clock cap; without `iters` the time budget alone sets the schedule
        cfg.setdefault("train", {})["time_budget_min"] = plan["time_budget_min"]
        if plan.get("iters"):
            cfg["train"]["iters"] = int(plan["iters"])
        if not (rdir / "final.pt").exists():
            if train_data is None:
                train_data, val_data = load_cropset(train_dir, progress), load_cropset(val_dir, progress)
            log.info("ablation step %s: training run %s (%s iterations, at most %s min)", name, run,
                     plan.get("iters", "-"), plan["time_budget_min"])
            train(cfg, rdir, train_data, val_data, threads, progress)
        if eval_data is None:
            eval_data = load_cropset(eval_dir, progress)
        model, ck = load_checkpoint(rdir / "final.pt")
        use_dfi = bool(step.get("eval_depth")) and model.dfi is not None
        r = evaluate_model(model, eval_data, use_dfi=use_dfi, progress=progress, desc=f"AED-sim {name}")
        rec = {"name": name, "label": step["label"], "run": run, "group": step.get("group", "main"),
               "eval_depth": use_dfi, "train_iters": ck.get("iter"), "train_images": ck.get("train_images"),
               "train_seconds": ck.get("train_seconds"),
               "paper_miou": plan.get("paper", {}).get(name), **_metrics(r)}
        res_file.write_text(json.dumps(rec, indent=1) + "\n")
        log.info("ablation step %s: AED-sim mIoU %.2f F1 %.2f Acc %.2f", name, 100 * r["miou"], 100 * r["f1"],
                 100 * r["acc"])
        results.append(rec)
    summary = out / "results.json"
    summary.write_text(json.dumps({"plan": str(plan_path), "time_budget_min": plan["time_budget_min"],
                                   "iters": plan.get("iters"),
                                   "eval": str(eval_dir), "steps": results}, indent=1) + "\n")
    log.info("wrote %s", summary)
    return summary


def plot_ablation(results_path: str | Path, out_png: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = json.loads(Path(results_path).read_text())
    steps = res["steps"]
    labels = [s["label"] for s in steps]
    x = list(range(len(steps)))
    fig, ax = plt.subplots(figsize=(11, 4.8))
    colours = [{"main": "#4c72b0", "pretraining": "#c44e52"}.get(s["group"], "#dd8452") for s in steps]
    ax.bar(x, [100 * s["miou"] for s in steps], color=colours, label="mIoU (AED-sim, ours)")
    ax.plot(x, [100 * s["f1"] for s in steps], "o", color="#55a868", label="F1 (ours)")
    ax.plot(x, [100 * s["acc"] for s in steps], "s", color="#8172b2", label="Acc (ours)")
    px = [i for i, s in enumerate(steps) if s.get("paper_miou") is not None]
    ax.plot(px, [steps[i]["paper_miou"] for i in px], "k--^", label="mIoU, paper (DINOv2 ViT-B, AED)")
    for i, s in enumerate(steps):
        ax.text(i, 100 * s["miou"] + 1, f"{100 * s['miou']:.1f}", ha="center", fontsize=8)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("%")
    ax.set_ylim(0, 100)
    budget = (f"{res['iters']} iterations of batch 16 per step" if res.get("iters")
              else f"{res['time_budget_min']} min of training per step")
    ax.set_title(f"GAT ablation on AED-sim ({budget}, 2 CPU cores)")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    out_png = Path(out_png)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png
