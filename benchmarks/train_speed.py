"""Training throughput of the real trainer step, the previous trainer against this one,
side by side in one process (issue 12 item 5).

    python benchmarks/train_speed.py --data /tmp/speed-data --stage both \\
        --init models/car-stage2.pt --c3dpo models/car-c3dpo.pt

"old" is draco_cli/ at --baseline (a git ref, default the commit before the speed work),
extracted with `git archive` into a temporary package and run with its own defaults; "new"
is the working tree's Trainer with its defaults (or --new key=value overrides, repeatable,
e.g. --new precision=fp32). Both run the same triplets; each measured chunk is --chunk
steps of one trainer (batch building included, as in Trainer.run), and the trainers
alternate chunk by chunk for --rounds rounds, so that load from other processes on the
machine falls on both alike. Prints the median seconds per step and triplets/s
(= target images/s: a step of B triplets predicts B target images; the two neighbours of
each triplet are only warped, stage 2 also runs them forward without gradients).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import ROOT, extract_package
import guard

BASELINE = "f1be298"   # the trainer before issue 12 item 5


def load_baseline(ref: str, into: Path):
    """draco_cli/ at git ref ref as the package draco_prev (its imports are relative)."""
    extract_package(ref, into)
    (into / "draco_cli").rename(into / "draco_prev")
    sys.path.insert(0, str(into))
    return importlib.import_module("draco_prev.train.trainer")


def parse_value(v: str):
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


class Old:
    """The previous Trainer, stepped exactly as its run() loop did."""

    def __init__(self, mod, cfg: dict):
        self.t = mod.Trainer(mod.TrainConfig(**cfg))
        self.make_batch = importlib.import_module("draco_prev.train.data").make_batch

    def steps(self, trips: list[np.ndarray]) -> None:
        t = self.t
        import torch

        for trip in trips:
            for g in t.opt.param_groups:
                g["lr"] = g["base_lr"] * t.lr_factor(t.step)
            batch = self.make_batch(t.train, trip, t.device, t.gen, t.cfg.jitter)
            batch["index"] = torch.from_numpy(trip[:, 0]).to(t.device)
            losses = t.process_batch(batch)
            t.opt.zero_grad(set_to_none=True)
            losses["total"].backward()
            t.opt.step()
            t.step += 1
            {k: float(v.detach()) for k, v in losses.items()}


class New:
    def __init__(self, cfg: dict):
        from draco_cli.train.trainer import TrainConfig, Trainer

        self.t = Trainer(TrainConfig(**cfg))

    def steps(self, trips: list[np.ndarray]) -> None:
        for batch in self.t._batches(trips):
            self.t.train_step(batch)


def bench_stage(stage: str, args, old_mod, tmp: Path) -> list[dict]:
    base = dict(data=str(args.data), stage=stage, batch_size=args.batch_size, seed=0,
                threads=args.threads, checkpoint_every=10 ** 9)
    if stage == "nocs":
        base.update(init=str(args.init), c3dpo=str(args.c3dpo))
    new_cfg = {**base, **dict(args.new)}
    runs = {"old": Old(old_mod, {**base, "out": str(tmp / f"old-{stage}")}),
            "new": New({**new_cfg, "out": str(tmp / f"new-{stage}")})}
    trips = runs["old"].t.trips
    rng = np.random.default_rng(0)
    order = rng.permutation(len(trips))

    def chunk(k):
        idx = [order[(k * args.batch_size + j) % len(order)] for j in
               range(args.chunk * args.batch_size)]
        return [trips[idx[i:i + args.batch_size]] for i in range(0, len(idx), args.batch_size)]

    warm = {}
    for name, r in runs.items():      # warm-up (and compilation, where enabled)
        t0 = time.perf_counter()
        r.steps(chunk(0)[:args.warmup])
        warm[name] = time.perf_counter() - t0
    per_step = {name: [] for name in runs}
    for rd in range(args.rounds):
        names = list(runs) if rd % 2 == 0 else list(runs)[::-1]
        for name in names:
            t0 = time.perf_counter()
            runs[name].steps(chunk(rd + 1))
            per_step[name].append((time.perf_counter() - t0) / args.chunk)
    out = []
    for name in runs:
        s = statistics.median(per_step[name])
        out.append({"stage": stage, "trainer": name, "s_per_step": s,
                    "triplets_per_s": args.batch_size / s, "warmup_s": warm[name],
                    "chunks": per_step[name]})
    out.append({"stage": stage, "speedup": out[0]["s_per_step"] / out[1]["s_per_step"],
                "new_config": {k: v for k, v in new_cfg.items() if k not in ("data",)},
                "new_runtime": json.loads((tmp / f"new-{stage}" / "config.json").read_text())
                ["runtime"]})
    return out


def curves(args, old_mod, tmp: Path) -> list[dict]:
    """--curves N: train N steps with each trainer from seeds 0 and 1 (one epoch of the
    speed data set is 60 steps: validation on the val split after each), and compare
    the loss curves and final val metrics: new - old at the same seed against old seed 1
    - old seed 0 (what noise alone moves)."""
    rows = []
    for stage in (("depth", "nocs") if args.stage == "both" else (args.stage,)):
        for seed in args.seeds:
            for name in ("old", "new"):
                cfg = dict(data=str(args.data), stage=stage, batch_size=args.batch_size,
                           seed=seed, threads=args.threads, max_steps=args.curves,
                           checkpoint_every=10 ** 9, out=str(tmp / f"c-{stage}-{name}-{seed}"))
                if stage == "nocs":
                    cfg.update(init=str(args.init), c3dpo=str(args.c3dpo))
                loss = []
                t0 = time.perf_counter()
                if name == "old":
                    t = old_mod.Trainer(old_mod.TrainConfig(**cfg))
                else:
                    from draco_cli.train.trainer import TrainConfig, Trainer

                    t = Trainer(TrainConfig(**{**cfg, **dict(args.new)}))
                t.run(lambda step, total, last: loss.append(last["total"]))
                wall = time.perf_counter() - t0
                val = [json.loads(x) for x in
                       (Path(cfg["out"]) / "metrics.jsonl").read_text().splitlines()]
                rows.append({"stage": stage, "trainer": name, "seed": seed, "loss": loss,
                             "val": val, "wall_s": wall})
                if args.json:   # after each run: a long comparison keeps what it has
                    args.json.write_text(json.dumps(rows))
                print(f"{stage} {name} seed {seed}: {len(loss)} steps in {wall:.0f} s, "
                      f"final val {({k: round(v, 4) for k, v in val[-1].items() if k.startswith('val_')})}",
                      flush=True)
    return rows


def print_curves(rows: list[dict], window: int) -> None:
    def get(stage, name, seed):
        return next(r for r in rows if (r["stage"], r["trainer"], r["seed"]) ==
                    (stage, name, seed))

    for stage in dict.fromkeys(r["stage"] for r in rows):
        seeds = sorted({r["seed"] for r in rows if r["stage"] == stage})
        if len(seeds) < 2:
            seeds = seeds * 2
        o0, o1, n0, n1 = (get(stage, name, s) for name, s in (
            ("old", seeds[0]), ("old", seeds[1]), ("new", seeds[0]), ("new", seeds[1])))
        n = len(o0["loss"])
        print(f"\n{stage}: total training loss, mean over steps")
        print(f"| steps | old seed {seeds[0]} | new seed {seeds[0]} | old seed {seeds[1]} | "
              f"new seed {seeds[1]} |")
        print("|---|---|---|---|---|")
        for a in range(0, n, window):
            m = [np.mean(r["loss"][a:a + window]) for r in (o0, n0, o1, n1)]
            print(f"| {a + 1}-{min(a + window, n)} | " + " | ".join(f"{v:.4f}" for v in m) + " |")
        print(f"\n{stage}: val metrics per epoch (step): old / new, per seed")
        keys = [k for k in o0["val"][-1] if k.startswith("val_")]
        print("| epoch | " + " | ".join(keys) + " |")
        print("|---|" + "---|" * len(keys))
        pairs = ((seeds[0], o0, n0), (seeds[1], o1, n1))[:1 if seeds[0] == seeds[1] else 2]
        for e in range(len(o0["val"])):
            for seed, o, nw in pairs:
                print(f"| {e + 1} (step {o['val'][e]['step']}), seed {seed} | " + " | ".join(
                    f"{o['val'][e][k]:.4f} / {nw['val'][e][k]:.4f}" for k in keys) + " |")
        print(f"wall: old {o0['wall_s']:.0f} / {o1['wall_s']:.0f} s, new {n0['wall_s']:.0f} / "
              f"{n1['wall_s']:.0f} s (validation and compilation included)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--stage", choices=("depth", "nocs", "both"), default="both")
    ap.add_argument("--init", type=Path, default=ROOT / "models" / "car-stage2.pt",
                    help="stage nocs: the checkpoint to start from")
    ap.add_argument("--c3dpo", type=Path, default=ROOT / "models" / "car-c3dpo.pt")
    ap.add_argument("--baseline", default=BASELINE, help="git ref of the old trainer")
    ap.add_argument("--new", action="append", default=[], metavar="KEY=VALUE",
                    type=lambda s: (s.split("=", 1)[0], parse_value(s.split("=", 1)[1])),
                    help="TrainConfig override of the new trainer (repeatable)")
    ap.add_argument("--batch-size", type=int, default=8)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--chunk", type=int, default=4, help="steps per measured chunk")
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--json", type=Path, help="write the results here too")
    ap.add_argument("--curves", type=int, default=0, metavar="STEPS",
                    help="instead of timing: train STEPS steps old and new, seeds 0 and 1, "
                         "and compare loss curves and val metrics")
    ap.add_argument("--window", type=int, default=30, help="--curves: steps per table row")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="--curves: seeds")
    args = ap.parse_args()
    stages = ("depth", "nocs") if args.stage == "both" else (args.stage,)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        old_mod = load_baseline(args.baseline, tmp / "src")
        import torch

        if args.curves:
            rows = curves(args, old_mod, tmp)
            print_curves(rows, args.window)
            if args.json:
                args.json.write_text(json.dumps(rows))
            return
        rows = []
        for stage in stages:
            rows += bench_stage(stage, args, old_mod, tmp)
    print(f"{torch.get_num_threads()} threads, batch {args.batch_size} triplets, "
          f"load average {os.getloadavg()[0]:.1f}; old = {args.baseline}, new = working tree "
          f"{dict(args.new) or 'defaults'}")
    print("| stage | trainer | s/step (median) | triplets/s = target images/s | warm-up s |")
    print("|---|---|---|---|---|")
    for r in rows:
        if "trainer" in r:
            print(f"| {r['stage']} | {r['trainer']} | {r['s_per_step']:.3f} | "
                  f"{r['triplets_per_s']:.1f} | {r['warmup_s']:.1f} |")
    for r in rows:
        if "speedup" in r:
            print(f"{r['stage']}: new/old speed-up {r['speedup']:.2f}x "
                  f"(runtime {r['new_runtime']})")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    guard.run(main)
