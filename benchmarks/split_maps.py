"""Model maps of a dataset split and the one frame fit, shared by the pose benchmarks."""
from __future__ import annotations

import numpy as np

from draco_cli.dataset import load_instance
from draco_cli.geometry.similarity import FrameFit, Similarity


def split_arguments(ap, every: int) -> None:
    """--data, --split (val), --every (every) and --threads on the argparse parser ap: the
    options of a benchmark that measures a model on one dataset split."""
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--every", type=int, default=every)
    ap.add_argument("--threads", type=int, default=0)


def predict_split(net, info, split: str, every: int = 1, instance_step: int = 1) -> list:
    """[(instance data, view index, maps)] for every instance_step-th instance of the split
    and every every-th view, through the runtime at the dataset's focal length."""
    out = []
    for name in info.split(split)[::instance_step]:
        d = load_instance(info, name)
        views = range(0, len(d.rgb), every)
        maps = net.predict([d.rgb[v].astype(np.float32) / 255 for v in views],
                           [float(d.K[0, 0])] * len(views))
        out += [(d, v, m) for v, m in zip(views, maps)]
    return out


def frame_fit(views: list, seed: int = 0) -> Similarity:
    """The one similarity from the model's NOCS to the GT NOCS over views, as `draco
    evaluate` fits it on its alignment split (on the pixels pose uses)."""
    frame = FrameFit(np.random.default_rng(seed))
    for d, v, m in views:
        frame.add(m.nocs, m.pose_pixels, d.nocs[v], d.mask[v])
    return frame.fit()


def in_frame(F: Similarity, nocs: np.ndarray) -> np.ndarray:
    """NOCS map (H, W, 3) mapped by F."""
    return F(nocs.reshape(-1, 3)).reshape(nocs.shape)


