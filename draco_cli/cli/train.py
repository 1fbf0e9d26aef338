"""`draco train`: weakly supervised training (stage 1: depth and mask)."""
from __future__ import annotations

import json
from pathlib import Path

import typer

from .common import fail

HELP = ("Train DRACO on a draco-synth/1 dataset with weak supervision only (masks, camera "
        "poses; keypoints for the NOCS stage). Stage 'depth' trains the encoder and the "
        "depth/mask decoder. Runs under torchrun for several processes.")
EPILOG = ("Examples:\n\n"
          "  draco train --data data/car --stage depth --out runs/car-stage1\n\n"
          "  torchrun --nproc_per_node 2 -m draco_cli train --data data/car --out runs/ddp")


def train(
    data: Path = typer.Option(..., "--data", help="Dataset folder."),
    out: Path = typer.Option(..., "--out", help="Run folder (config, checkpoint, metrics)."),
    stage: str = typer.Option("depth", "--stage", help="depth (stage 1)."),
    epochs: int = typer.Option(20, "--epochs"),
    batch_size: int = typer.Option(8, "--batch-size"),
    lr: float = typer.Option(2e-4, "--lr"),
    w_perceptual: float = typer.Option(0.0, "--perceptual", help="L_per weight (0 = off)."),
    vgg_weights: str = typer.Option("", "--vgg-weights", help="torchvision VGG-16 .pth"),
    seed: int = typer.Option(0, "--seed"),
    max_steps: int = typer.Option(0, "--max-steps", help="Stop after N steps (0 = all)."),
    checkpoint_every: int = typer.Option(500, "--checkpoint-every"),
    device: str = typer.Option("auto", "--device", help="auto, cpu or cuda."),
    threads: int = typer.Option(0, "--threads", help="CPU threads (0 = all)."),
    width: int = typer.Option(32, "--width", help="Encoder width (64 = standard ResNet)."),
    resnet: int = typer.Option(18, "--resnet", help="18, 34 or 50."),
    resume: bool = typer.Option(False, "--resume", help="Continue from OUT/checkpoint.pt."),
    quiet: bool = typer.Option(False, "--quiet", "-q"),
) -> None:
    import importlib.util

    if importlib.util.find_spec("torch") is None:
        fail("train", "training needs PyTorch: pip install 'draco[train]'")
    from ..dataset import DatasetError
    from ..train.trainer import TrainConfig, Trainer

    if stage != "depth":
        fail("train", f"--stage: {stage!r} is not available yet (only 'depth')")
    if resnet not in (18, 34, 50):
        fail("train", "--resnet: choose 18, 34 or 50")
    if resume and not (out / "checkpoint.pt").is_file():
        fail("train", f"{out / 'checkpoint.pt'}: nothing to resume")
    cfg = TrainConfig(data=str(data), out=str(out), stage=stage, epochs=epochs,
                      batch_size=batch_size, lr=lr, w_perceptual=w_perceptual,
                      vgg_weights=vgg_weights, seed=seed, max_steps=max_steps,
                      checkpoint_every=checkpoint_every, device=device, threads=threads,
                      net={"depth": resnet, "width": width})
    try:
        trainer = Trainer(cfg, resume=resume)
    except (DatasetError, ValueError) as e:
        fail("train", str(e))
    if quiet or trainer.rank != 0:
        result = trainer.run()
    else:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, \
            TimeElapsedColumn, TimeRemainingColumn

        with Progress(TextColumn("train"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                      TimeRemainingColumn(), console=Console(stderr=True)) as bar:
            task = bar.add_task("train", total=trainer.total_steps, info="")

            def update(step, total, losses):
                info = " ".join(f"{k[:5]} {v:.3f}" for k, v in losses.items()
                                if k in ("total", "photometric", "mask_bce", "smooth"))
                bar.update(task, completed=step, info=info)

            result = trainer.run(update)
    if trainer.rank == 0:
        print(json.dumps(result))
