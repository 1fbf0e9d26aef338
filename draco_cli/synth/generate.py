"""`draco render`: generate a DRACO-Synth dataset ("draco-synth/1", docs/DATASET.md).

Every instance draws from its own random stream, seeded by (seed, category,
index), so the output does not depend on the number of workers or on the
order in which instances finish: same seed and settings, same bytes. Each
instance is written into a hidden temporary folder and renamed when
complete, so an interrupted run leaves no half-written instance, and a rerun
with the same settings continues where it stopped.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from .. import __version__, files
from ..shard import in_shard
from ..geometry.camera import intrinsics_from_fov
from ..dataset import dataset_json, round_list, write_cameras, write_instance_meta, write_view
from ..errors import DracoError

CATEGORIES = ("car", "airplane")
_CATEGORY_CODE = {"car": 1, "airplane": 2}
FOV_X_DEG = 48.0            # horizontal field of view of the dataset camera
DIAGONAL_RANGE = (0.9, 1.1)  # instance bounding-box diagonals, scene units
DEPTH_SCALE = 1e-4          # 16-bit depth PNG step: 0.1 mm at d = 1 m, max 6.55
DEPTH_SCALE_FRAMED = 2.5e-4  # with randomized framing small objects sit up to ~10 away
TMP_PREFIX = ".tmp-"
# Domain randomization stages (docs/DATASET.md), each with its own random
# stream, so that switching one off leaves the others' draws unchanged and
# switching all off renders exactly the first generator's bytes.
STAGES = ("framing", "scene", "background", "occluders", "camera", "paint", "signage",
          "proportions")
_STAGE_CODE = {name: 101 + i for i, name in enumerate(STAGES)}


# Limits of one render, checked before anything is made: instance names have five
# digits; a view's ray caster holds about 140 bytes per pixel (2048x2048: 0.6 GB).
MAX_INSTANCES = 100_000
MAX_SIDE = 4096


class RenderError(DracoError):
    """Bad settings or an output folder we must not write into."""


@dataclass(frozen=True)
class RenderSettings:
    category: str
    instances: int
    views: int
    width: int
    height: int
    seed: int
    antialias: bool = True
    randomize: tuple[str, ...] = STAGES   # domain randomization stages; () = none

    def validate(self) -> None:
        bad = [r for r in self.randomize if r not in STAGES]
        if bad:
            raise RenderError(f"--randomize: unknown stage {bad[0]!r} "
                              f"(choose from {', '.join(STAGES)}, all or none)")
        if self.category not in CATEGORIES:
            raise RenderError(f"--category: unknown category {self.category!r} "
                              f"(choose from {', '.join(CATEGORIES)})")
        for name, value in (("--instances", self.instances), ("--views", self.views),
                            ("--size", min(self.width, self.height))):
            if value <= 0:
                raise RenderError(f"{name}: must be positive, got {value}")
        if self.views > 999:
            raise RenderError("--views: at most 999 views per instance")
        if self.instances > MAX_INSTANCES:
            raise RenderError(f"--instances: at most {MAX_INSTANCES} (names run to "
                              f"{instance_name(self.category, MAX_INSTANCES - 1)}), got "
                              f"{self.instances}")
        if min(self.width, self.height) < 16:
            raise RenderError(f"--size: at least 16x16, got {self.width}x{self.height}")
        if max(self.width, self.height) > MAX_SIDE:
            raise RenderError(f"--size: at most {MAX_SIDE} pixels a side, got "
                              f"{self.width}x{self.height}")
        if self.seed < 0:
            raise RenderError(f"--seed: must be at least 0, got {self.seed}")

    def K(self) -> np.ndarray:
        """The reference intrinsics (every view's without randomized framing)."""
        return intrinsics_from_fov(self.width, self.height, FOV_X_DEG)

    @property
    def depth_scale(self) -> float:
        return DEPTH_SCALE_FRAMED if "framing" in self.randomize else DEPTH_SCALE


def parse_stages(text: str) -> tuple[str, ...]:
    """'all', 'none' or a comma list of STAGES -> the stages, in STAGES order."""
    text = text.strip().lower()
    if text == "all":
        return STAGES
    if text in ("none", ""):
        return ()
    names = {t.strip() for t in text.split(",") if t.strip()}
    bad = sorted(names - set(STAGES))
    if bad:
        raise RenderError(f"--randomize: unknown stage {bad[0]!r} "
                          f"(choose from {', '.join(STAGES)}, all or none)")
    return tuple(n for n in STAGES if n in names)


def _stage_rng(s: RenderSettings, index: int, stage: str, view: int = -1
               ) -> np.random.Generator:
    """The random stream of one randomization stage, for an instance (view -1) or a view."""
    return np.random.default_rng([s.seed, _CATEGORY_CODE[s.category], index,
                                  _STAGE_CODE[stage], view + 1])


def instance_name(category: str, index: int) -> str:
    return f"{category}_{index:05d}"


def split_instances(names: list[str], seed: int, category: str) -> dict[str, list[str]]:
    """80 / 10 / 10 split by instance (at least one val and test once there are 3)."""
    rng = np.random.default_rng([seed, _CATEGORY_CODE[category], 0xC0FFEE])
    order = [names[i] for i in rng.permutation(len(names))]
    n = len(names)
    n_eval = max(1, int(round(0.1 * n))) if n >= 3 else 0
    test = sorted(order[:n_eval])
    val = sorted(order[n_eval:2 * n_eval])
    train = sorted(order[2 * n_eval:])
    return {"train": train, "val": val, "test": test}


def dataset_meta(s: RenderSettings) -> dict:
    from . import airplane, car

    names = [instance_name(s.category, i) for i in range(s.instances)]
    module = car if s.category == "car" else airplane
    return dataset_json(
        s.category, (s.width, s.height), module.KEYPOINT_NAMES, names,
        split_instances(names, s.seed, s.category), s.depth_scale, K=round_list(s.K()),
        views_per_instance=s.views,
        generator={"name": "draco render", "version": __version__, "seed": s.seed,
                   "settings": {**asdict(s), "randomize": list(s.randomize)},
                   "fov_x_deg": FOV_X_DEG,
                   "diagonal_range": list(DIAGONAL_RANGE)})


# ---------------------------------------------------------------- one instance
@dataclass
class _Plan:
    """What an instance's randomization stages drew for all of its views."""

    K: np.ndarray                 # (3, 3) the instance's camera
    poses: np.ndarray             # (V, 4, 4) T_world_cam
    scene: object | None          # scene.Scene (scene stage) or None
    kind: str | None              # scene type that picks backgrounds (background stage)
    look: object | None           # capture.CameraLook (camera stage) or None
    floor: np.ndarray | None      # (3,) sRGB floor colour a studio backdrop matches


def _plan(s: RenderSettings, index: int, rng: np.random.Generator, shape, diagonal: float,
          app):
    """The instance-level draws of every stage; returns (plan, appearance after lights).

    The order of draws from the base stream ``rng`` is the first generator's,
    so that with no stage on the bytes are the same.
    """
    from .backgrounds import photo_crop
    from .render import box_corners, helical_path

    on = set(s.randomize)
    scene = kind = None
    if "scene" in on:
        from .scene import apply_light, sample_scene

        srng = _stage_rng(s, index, "scene")
        scene, light = sample_scene(srng, s.category, shape.vertices, photo_crop)
        app = apply_light(srng, app, light)
        kind = scene.kind
    elif "background" in on:
        from .scene import SCENE_TYPES, choose_weighted

        kind = choose_weighted(_stage_rng(s, index, "background"), SCENE_TYPES[s.category])
    if "framing" in on:
        from .framing import framed_path, instance_K

        frng = _stage_rng(s, index, "framing")
        K = instance_K(frng, s.width, s.height)
        grounded = scene is not None and scene.ground is not None
        # The silhouette's extent, not the box's, sets the size (a wing's box is mostly empty).
        points = shape.vertices[::max(1, len(shape.vertices) // 500)]
        poses = framed_path(frng, s.views, diagonal, K, s.width, s.height, points,
                            "grounded" if grounded else s.category)
    else:
        K = s.K()
        corners = box_corners(shape.vertices.min(0), shape.vertices.max(0))
        poses = helical_path(rng, s.views, diagonal, K, s.width, s.height, corners)
    look = None
    if "camera" in on:
        from .capture import sample_look

        look = sample_look(_stage_rng(s, index, "camera"))
    floor = None
    if scene is not None and scene.ground is not None:
        floor = np.clip(scene.ground.lit_colour, 0, 1) ** (1 / 2.2)
    return _Plan(K, poses, scene, kind if "background" in on else None, look, floor), app


def _render_view(s: RenderSettings, index: int, v: int, plan: _Plan, renderer,
                 rng: np.random.Generator):
    """View v: background, object, occluders and bands (out of the ground truth), camera."""
    from .backgrounds import background, photo_background, scene_background

    on = set(s.randomize)
    T = plan.poses[v]
    if plan.kind is not None:
        bg = scene_background(_stage_rng(s, index, "background", v), plan.kind, plan.K, T,
                              s.width, s.height, plan.floor)
    else:
        bg = background(rng, s.width, s.height)
    if "signage" in on and plan.kind is not None:
        from .backgrounds import view_directions
        from .signage import SCENES, SIGNED_SHARE, add_signage

        grng = _stage_rng(s, index, "signage", v)
        if plan.kind in SCENES and grng.random() < SIGNED_SHARE:
            C = T[:3, 3]          # the camera's centre; the object sits at the origin
            bg = add_signage(grng, bg, *view_directions(plan.K, T, s.width, s.height),
                             float(plan.K[0, 0]), float(np.arcsin(-C[1] / np.linalg.norm(C))))
    orng = _stage_rng(s, index, "occluders", v) if "occluders" in on else None
    if orng is not None:
        from .occluders import DISTRACTOR_SHARE, add_distractors

        if orng.random() < DISTRACTOR_SHARE:
            bg = add_distractors(orng, bg, photo_background)
    view = renderer.render(plan.K, T, bg)
    hidden = None
    if orng is not None:
        from .occluders import OCCLUDED_SHARE, occlude

        if orng.random() < OCCLUDED_SHARE:
            rgb, cover = occlude(orng, view.rgb, view.mask, photo_background)
            view.rgb, hidden = rgb, cover >= 0.5
    if "framing" in on:
        from .framing import letterbox_bands

        bands = letterbox_bands(_stage_rng(s, index, "framing", v), s.width, s.height)
        # Bands that would hide most of the object are left out for this view.
        if bands is not None and (view.mask & ~bands).sum() >= 0.5 * view.mask.sum():
            view.rgb[bands] = 0
            hidden = bands if hidden is None else hidden | bands
    if hidden is not None:
        _hide(view, hidden)
    if plan.look is not None:
        from .capture import capture

        view.rgb = capture(_stage_rng(s, index, "camera", v), view.rgb, plan.look)
    return view


def render_instance(s: RenderSettings, index: int, out: Path, threads: int = 0) -> int:
    """Render instance ``index`` into ``out``/<name>; returns the number of views."""
    from . import airplane, car
    from .render import Renderer
    from .shading import sample_appearance

    name = instance_name(s.category, index)
    rng = np.random.default_rng([s.seed, _CATEGORY_CODE[s.category], index])
    module = car if s.category == "car" else airplane
    params = module.sample_params(rng)
    if "proportions" in s.randomize and s.category == "car":
        params = car.vary_proportions(_stage_rng(s, index, "proportions"), params)
    diagonal = float(rng.uniform(*DIAGONAL_RANGE))
    shape = module.build(params, diagonal)
    body = shape.vertices[shape.triangles[shape.part_ids == 1]].mean(axis=1)
    app = sample_appearance(rng, s.category, body, diagonal)
    if "paint" in s.randomize:
        from .paint import repaint

        app = repaint(_stage_rng(s, index, "paint"), s.category, app)
    plan, app = _plan(s, index, rng, shape, diagonal, app)
    renderer = Renderer(shape, app, antialias=s.antialias, threads=threads,
                        surroundings=plan.scene)

    tmp = out / f"{TMP_PREFIX}{name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    keypoints = []
    for v in range(len(plan.poses)):
        view = _render_view(s, index, v, plan, renderer, rng)
        write_view(tmp, v, view.rgb, view.mask, view.depth, view.nocs, s.depth_scale, fast=True,
                   atomic=False)
        keypoints.append(view.keypoints)
    write_cameras(tmp, plan.K, (s.width, s.height), plan.poses, np.array(keypoints))
    write_instance_meta(
        tmp, name, s.category, diagonal, shape.keypoint_names,
        shape.keypoints / diagonal + 0.5,
        bbox_extent=round_list(shape.vertices.max(0) - shape.vertices.min(0)),
        params={k: (round(v, 6) if isinstance(v, float) else v) for k, v in params.items()},
        appearance=app.summary(), triangles=int(len(shape.triangles)),
        **({"scene": plan.scene.summary()} if plan.scene is not None else {}))
    os.replace(tmp, out / name)
    return s.views


def _hide(view, hidden: np.ndarray) -> None:
    """Take pixels hidden (H, W) bool by an occluder or a band out of the view's ground truth."""
    view.mask = view.mask & ~hidden
    view.depth = np.where(hidden, 0, view.depth).astype(np.float32)
    view.nocs = np.where(hidden[..., None], 0, view.nocs).astype(np.float32)
    kp = view.keypoints
    h, w = hidden.shape
    u = np.clip(np.rint(kp[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.rint(kp[:, 1]).astype(int), 0, h - 1)
    kp[hidden[v, u], 2] = 0


# ---------------------------------------------------------------- the dataset
LOCK_NAME = ".draco-render.lock"   # held by `draco render` while it writes (cli/render.py)


def prepare_output(out: Path, s: RenderSettings, overwrite: bool) -> list[int]:
    """Make ``out`` ready and return the instance indices still to render.

    An empty or missing folder is started; one holding a dataset with the
    same settings is continued; one holding a draco dataset with other
    settings is replaced with ``overwrite`` (only the dataset's own entries
    are deleted: dataset.json, its instance folders, temporary folders; a
    folder that also holds anything else is refused); a folder holding
    files that are not a draco dataset is always refused, --overwrite or not,
    so that no user file is ever deleted.
    """
    if str(out).strip() == "":
        raise RenderError("--out: empty path; give the dataset folder")
    meta = dataset_meta(s)
    if out.exists() and not out.is_dir():
        raise RenderError(f"{out}: exists and is not a folder")
    entries = [c for c in out.iterdir() if c.name != LOCK_NAME] if out.is_dir() else []
    if entries:
        existing = None
        try:
            existing = files.read_json(out / "dataset.json")
        except files.DracoIOError:
            pass
        if existing != meta:
            ours = _dataset_entries(existing)
            if ours is None:
                shown = ", ".join(sorted(c.name for c in entries)[:3])
                raise RenderError(f"{out}: folder holds files that are not a draco dataset "
                                  f"({shown}{', ...' if len(entries) > 3 else ''}); "
                                  "--overwrite replaces only a draco dataset: choose an "
                                  "empty or new folder")
            if not overwrite:
                raise RenderError(f"{out}: folder holds a dataset rendered with other "
                                  "settings; use --overwrite to replace it")
            foreign = sorted(c.name for c in entries if not (
                c.name.startswith(TMP_PREFIX) and c.is_dir() and not c.is_symlink()
                or c.name in ours and (c.name == "dataset.json" or c.is_dir()
                                       and not c.is_symlink())))
            if foreign:
                raise RenderError(f"{out}: folder holds {', '.join(foreign[:3])}"
                                  f"{', ...' if len(foreign) > 3 else ''} besides the "
                                  "dataset; --overwrite deletes only the dataset's own files: "
                                  "move them away first")
            try:
                (out / "dataset.json").unlink()     # first: the folder is no dataset now
                for child in entries:
                    if child.is_dir():
                        shutil.rmtree(child)
            except OSError as e:
                raise RenderError(f"{out}: cannot replace the dataset "
                                  f"({e.strerror or e})") from None
    try:
        out.mkdir(parents=True, exist_ok=True)
        for child in out.glob(TMP_PREFIX + "*"):   # leftovers of an interrupted run
            shutil.rmtree(child, ignore_errors=True)
        if not (out / "dataset.json").exists():
            files.write_json(out / "dataset.json", meta)
    except OSError as e:
        raise RenderError(f"{out}: cannot write here ({e.strerror or e})") from None
    return [i for i in range(s.instances) if not (out / instance_name(s.category, i)).is_dir()]


def _dataset_entries(meta) -> set[str] | None:
    """Names a draco dataset (parsed dataset.json) owns in its folder; None if not one."""
    from ..dataset import FORMAT

    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        return None
    names = meta.get("instances")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        return None
    return {"dataset.json", *(n for n in names if n and "/" not in n and n not in (".", ".."))}


_PARENT = [0]      # the render's pid, seen from a worker


def _parent_gone() -> None:
    """Leave at once, silently, when the render that started this worker has died (kill -9):
    multiprocessing would print a BrokenPipe traceback per worker on sending a result."""
    if os.getppid() != _PARENT[0]:
        os._exit(0)


def _watch_parent() -> None:
    import time

    while True:
        time.sleep(0.5)
        _parent_gone()


def _worker_init(parent: int) -> None:
    import threading

    import cv2

    from .backgrounds import photos

    _PARENT[0] = parent
    threading.Thread(target=_watch_parent, daemon=True).start()
    cv2.setNumThreads(1)
    photos()  # decode the background photos once per worker, up front


def _worker(job: tuple[RenderSettings, int, str]) -> int:
    s, index, out = job
    n = render_instance(s, index, Path(out), threads=1)
    _parent_gone()
    return n


def render_dataset(s: RenderSettings, out: str | os.PathLike, workers: int = 1,
                   overwrite: bool = False,
                   on_progress: Callable[[int, int], None] | None = None,
                   shard: tuple[int, int] = (0, 1)) -> int:
    """Render the dataset (or its ``shard``); returns the number of views rendered by this
    call.

    A shard's folder holds the whole dataset's dataset.json and its own instances: the
    folders of N shards copied together are byte for byte the folder one run makes, and
    a run without a shard into a shard's folder completes it (docs/DATASET.md).
    on_progress(views_done_now, views_total_to_do) is called after each instance.
    """
    s.validate()
    if workers <= 0:
        raise RenderError(f"--workers: must be positive, got {workers}")
    out = Path(out)
    todo = [i for i in prepare_output(out, s, overwrite) if in_shard(i, shard)]
    total = len(todo) * s.views
    done = 0
    if on_progress:
        on_progress(0, total)
    for n in _run(s, todo, out, workers):
        done += n
        if on_progress:
            on_progress(done, total)
    return done


def _run(s: RenderSettings, todo: list[int], out: Path, workers: int) -> Iterator[int]:
    if workers == 1 or len(todo) <= 1:
        for i in todo:
            yield render_instance(s, i, out, threads=0 if workers == 1 else workers)
        return
    # spawn, not fork: Open3D and OpenCV keep thread pools that do not survive fork.
    ctx = mp.get_context("spawn")
    # the resource tracker outlives a killed render and would warn of the pool's semaphores;
    # they are the kernel's to reclaim, so no warning (the tracker reads this at its start)
    os.environ.setdefault("PYTHONWARNINGS",
                          "ignore:resource_tracker:UserWarning:multiprocessing.resource_tracker")
    with _child_env(WORKER_THREADS):   # the workers start in Pool()
        pool = ctx.Pool(min(workers, len(todo)), initializer=_worker_init,
                        initargs=(os.getpid(),))
    with pool:
        yield from pool.imap_unordered(_worker, [(s, i, str(out)) for i in todo])


# The workers already fill the cores: NumPy's OpenBLAS (and OpenMP, were a library to use
# it) would start a thread pool per worker that competes with the other workers.
WORKER_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _child_env(values: dict[str, str]) -> Iterator[None]:
    """Set environment variables while worker processes are started (they read them at
    their start), then restore the parent's; a variable the user set is kept."""
    added = [k for k in values if k not in os.environ]
    os.environ.update({k: values[k] for k in added})
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)
