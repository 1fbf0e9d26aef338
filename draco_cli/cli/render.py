"""`draco render`: generate a DRACO-Synth dataset."""
from __future__ import annotations

import re
from pathlib import Path

import typer

from .checks import cpu_cores
from .common import fail, progress

HELP = ("Render a DRACO-Synth dataset: procedural cars or airplanes over photo backgrounds, "
        "50 views per instance on a helical path, with masks, depth, NOCS, camera poses and "
        "2D keypoints (format draco-synth/1, see docs/DATASET.md). Domain randomization "
        "(--randomize) varies framing, scene and light, backgrounds, occluders, the "
        "camera, paint, signage on the wall behind and a car's proportions; --randomize none "
        "renders the first "
        "generator's data.")
EPILOG = ("Examples:\n\n"
          "  draco render --category car --instances 100 --views 50 --size 128x128 "
          "--seed 0 --out data/car\n\n"
          "  draco render -c car -n 20 --randomize framing,camera --out ablation\n\n"
          "  draco render --category airplane --instances 8 --out demo --workers 2\n\n"
          "  draco render -c car -n 1000 --seed 0 --shard 3/8 --out part3   (machine 3 of 8)")


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (width, height); RenderError when it is not two positive integers."""
    from ..synth.generate import RenderError

    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise RenderError(f"--size: expected WIDTHxHEIGHT such as 128x128, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w <= 0 or h <= 0:
        raise RenderError(f"--size: width and height must be positive, got {text!r}")
    return w, h


def render(
    category: str = typer.Option(..., "--category", "-c", help="car or airplane."),
    instances: int = typer.Option(..., "--instances", "-n", help="Number of object instances."),
    views: int = typer.Option(50, "--views", help="Views per instance."),
    size: str = typer.Option("128x128", "--size", help="Image size WIDTHxHEIGHT."),
    seed: int = typer.Option(0, "--seed", help="Random seed; same seed, same bytes."),
    out: str = typer.Option(..., "--out", "-o", help="Output folder (one render at a time: a "
                                                     "second run into it is refused)."),
    workers: int = typer.Option(1, "--workers", "-w", help="Parallel worker processes."),
    antialias: bool = typer.Option(True, "--antialias/--no-antialias",
                                   help="Supersample high-contrast edges of the RGB."),
    randomize: str = typer.Option(
        "all", "--randomize",
        help="Domain randomization stages: all, none, or a comma list of framing, scene, "
             "background, occluders, camera, paint, signage, proportions."),
    overwrite: bool = typer.Option(False, "--overwrite",
                                   help="Replace a draco dataset rendered with other settings "
                                        "(only its dataset.json, instance and temporary "
                                        "folders are deleted). A folder holding files that "
                                        "are not a draco dataset, or other files besides "
                                        "one, is refused even with --overwrite."),
    shard: str = typer.Option("0/1", "--shard",
                              help="K/N: render only every N-th instance from K (0 <= K < N), "
                                   "one machine's share; the N folders copied together are "
                                   "the whole dataset, byte for byte."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    from ..errors import DracoError
    from ..synth.backgrounds import MissingBackgrounds
    from ..shard import parse_shard
    from ..synth.generate import RenderError, RenderSettings, parse_stages, render_dataset
    from ..synth.lock import render_lock

    if not out.strip():
        fail("render", "--out: empty path; give the dataset folder (use . for the current "
             "one)")
    folder = Path(out)
    try:
        width, height = parse_size(size)
        settings = RenderSettings(category, instances, views, width, height, seed, antialias,
                                  parse_stages(randomize))
        settings.validate()
        part = parse_shard(shard)
        if workers <= 0:
            raise RenderError(f"--workers: must be positive, got {workers}")
        if workers > 4 * cpu_cores():    # more processes would only share the same cores
            raise RenderError(f"--workers: at most {4 * cpu_cores()} (4 per CPU core this "
                              f"process may use), got {workers}")
        with render_lock(folder):
            if quiet:
                render_dataset(settings, folder, workers, overwrite, shard=part)
            else:
                with progress(f"render {category}", "views") as update:
                    render_dataset(settings, folder, workers, overwrite, on_progress=update,
                                   shard=part)
    except (DracoError, MissingBackgrounds) as e:
        fail("render", str(e))
    except OSError as e:   # a full disk while rendering: finished instances are kept
        fail("render", f"{folder}: cannot write ({e.strerror or e}); rerun the same command "
             "to continue", code=1)
