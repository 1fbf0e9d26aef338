"""Training data: nearby-view triplets from a draco-synth/1 dataset.

Reads only what weak supervision may use: RGB, masks, intrinsics, camera
poses (and, for C3DPO later, keypoints). Ground-truth depth and NOCS are
loaded by `ValidationSet` alone, for measurement. Images are decoded once
and held as uint8 arrays (200 instances x 50 views x 128 x 128: 0.5 GB).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ..conventions import ISOLATION_GREY
from ..dataset import DatasetError, DatasetInfo, load_instance

# Instances read at once: file reads and PNG decoding release the GIL, so threads
# overlap the disk's latency (20,000 views read one instance at a time: minutes).
LOAD_THREADS = 8


@dataclass
class ViewStore:
    rgb: np.ndarray         # (N, H, W, 3) uint8
    mask: np.ndarray        # (N, H, W) bool
    K: np.ndarray           # (N, 3, 3) float32
    T_world_cam: np.ndarray  # (N, 4, 4) float64
    instance: np.ndarray    # (N,) int: which instance
    view: np.ndarray        # (N,) int: view index within the instance
    depth: np.ndarray | None = None   # (N, H, W) float32, validation only
    nocs: np.ndarray | None = None    # (N, H, W, 3) float16, validation only

    @classmethod
    def load(cls, info: DatasetInfo, names: list[str], ground_truth: bool = False,
             views: slice | None = None) -> "ViewStore":
        rgb, mask, K, T, inst, view, depth, nocs = [], [], [], [], [], [], [], []
        pool = ThreadPoolExecutor(max(1, min(LOAD_THREADS, len(names))))
        try:
            loaded = pool.map(lambda n: load_instance(info, n, ground_truth=ground_truth),
                              names)
            for i, (name, d) in enumerate(zip(names, loaded)):   # in the order of names
                sel = np.arange(len(d.rgb))
                sel = sel[views] if views is not None else sel
                rgb.append(d.rgb[sel])
                mask.append(d.mask[sel])
                K.append(np.repeat(d.K[None].astype(np.float32), len(sel), 0))
                T.append(d.T_world_cam[sel])
                inst.append(np.full(len(sel), i))
                view.append(sel)
                if ground_truth:
                    if d.depth is None:
                        raise DatasetError(f"{info.root / name}: validation needs depth maps")
                    depth.append(d.depth[sel])
                    nocs.append(d.nocs[sel].astype(np.float16))
        finally:                  # after an error too: the reads not started are dropped
            pool.shutdown(cancel_futures=True)
        return cls(np.concatenate(rgb), np.concatenate(mask), np.concatenate(K),
                   np.concatenate(T), np.concatenate(inst), np.concatenate(view),
                   np.concatenate(depth) if ground_truth else None,
                   np.concatenate(nocs) if ground_truth else None)


def triplets(store: ViewStore) -> np.ndarray:
    """(M, 3) indices into the store: target, previous and next view of one instance."""
    out = []
    for i in np.unique(store.instance):
        idx = np.flatnonzero(store.instance == i)
        idx = idx[np.argsort(store.view[idx])]
        for k in range(1, len(idx) - 1):
            if store.view[idx[k + 1]] - store.view[idx[k - 1]] == 2:  # consecutive views
                out.append((idx[k], idx[k - 1], idx[k + 1]))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def color_jitter(images: torch.Tensor, gen: torch.Generator, strength: float = 0.2
                 ) -> torch.Tensor:
    """The same random brightness / contrast / saturation / hue-ish shift for every image
    of a sample, so that photometric consistency holds. images (B, V, 3, H, W) in [0, 1]."""
    b = images.shape[0]
    r = lambda lo, hi: lo + (hi - lo) * torch.rand(b, 1, 1, 1, 1, generator=gen)  # noqa: E731
    x = images * r(1 - strength, 1 + strength)                            # brightness
    mean = x.mean(dim=(2, 3, 4), keepdim=True)
    x = (x - mean) * r(1 - strength, 1 + strength) + mean                 # contrast
    gray = x.mean(dim=2, keepdim=True)
    x = (x - gray) * r(1 - strength, 1 + strength) + gray                 # saturation
    gains = 1 + strength * 0.25 * (2 * torch.rand(b, 1, 3, 1, 1, generator=gen) - 1)
    return (x * gains).clamp(0, 1)                                        # a colour cast


# How the first pass's foreground differs from the object (isolation_inputs), by default:
# it reaches past the outline by up to ISOLATION_SPREAD of the image's height (the
# runtime keeps ISOLATION_KEEP = 4 of 128 network pixels around it, and masks run over),
# and in ISOLATION_JOINED of the samples it joins a region of the wall to the object: a
# column through it from the top (the turntable photos' commonest error,
# docs/RESULTS.md) or a block against its top or sides (lettering, a door, a reflection).
ISOLATION_SPREAD = 0.06
ISOLATION_JOINED = 0.5


def isolation_inputs(images: torch.Tensor, masks: torch.Tensor, gen: torch.Generator,
                     share: float, spread: float = ISOLATION_SPREAD,
                     joined: float = ISOLATION_JOINED) -> torch.Tensor:
    """The network's inputs for a model trained for the isolating pass (runtime,
    Model.set_isolate): in a share of the samples, every pixel outside a perturbed copy of
    the object's mask set to ISOLATION_GREY, as the second pass sees a photo greyed
    outside the first pass's foreground; the others unchanged. The training mask is
    weak supervision the losses read anyway; the perturbation keeps the object whole and
    adds what a first pass wrongly joins to it, so that the network learns to find the
    object within what is left, not to trust the grey edge. spread: the widest reach
    past the outline (a fraction of H); joined: the share with a region joined.

    images (B, 3, H, W) in [0, 1]; masks (B, 1, H, W) in {0, 1}; returns (B, 3, H, W)."""
    b, _, h, w = images.shape
    pick = torch.rand(b, generator=gen) < share
    if not pick.any():
        return images
    u = lambda n=1: torch.rand(n, generator=gen)  # noqa: E731
    keep = masks.detach().float().cpu().clone()
    for k in torch.nonzero(pick).flatten().tolist():
        m = keep[k:k + 1]
        r = int(u() * spread * h)
        if r > 0:       # a square's max as a row's then a column's: 2k, not k^2, a pixel
            m = F.max_pool2d(m, (1, 2 * r + 1), stride=1, padding=(0, r))
            m = F.max_pool2d(m, (2 * r + 1, 1), stride=1, padding=(r, 0))
        ys, xs = torch.nonzero(masks[k, 0].cpu() > 0.5, as_tuple=True)
        if len(ys) and float(u()) < joined:
            y0, y1, x0, x1 = int(ys.min()), int(ys.max()), int(xs.min()), int(xs.max())
            bw, bh = x1 - x0 + 1, y1 - y0 + 1
            if float(u()) < 0.5:      # a column from the top edge into the object
                cw = max(2, int((0.03 + 0.12 * float(u())) * w))
                cx = int(xs.float().mean() + (float(u()) - 0.5) * 0.3 * bw)
                m[..., :y0 + bh // 2, max(0, cx - cw // 2):cx + cw // 2 + 1] = 1
            else:                      # a block against the top or a side
                ew = max(2, int((0.1 + 0.4 * float(u())) * bw))
                eh = max(2, int((0.1 + 0.5 * float(u())) * bh))
                side = int(u() * 3)
                if side == 0:
                    ex = x0 + int(float(u()) * max(bw - ew, 1))
                    m[..., max(0, y0 - eh):y0 + 2, ex:ex + ew] = 1
                else:
                    ey = y0 + int(float(u()) * max(bh - eh, 1))
                    xa = max(0, x0 - ew) if side == 1 else x1 - 1
                    m[..., ey:ey + eh, xa:xa + ew + 2] = 1
        keep[k:k + 1] = m
    keep = keep.to(images.device) > 0.5
    keep = keep | ~pick.to(images.device).view(b, 1, 1, 1)
    return torch.where(keep, images, torch.full_like(images, ISOLATION_GREY))


def make_batch(store: ViewStore, trip: np.ndarray, device, gen: torch.Generator | None = None,
               jitter: float = 0.0, memory_format=torch.contiguous_format
               ) -> dict[str, torch.Tensor]:
    """Tensors for triplets trip (B, 3): target image, its two sources, mask, K, poses.
    memory_format: that of the images (B, 3, H, W), e.g. torch.channels_last."""
    imgs = torch.from_numpy(store.rgb[trip]).permute(0, 1, 4, 2, 3).float() / 255  # B,3v,3,H,W
    if jitter > 0 and gen is not None:
        imgs = color_jitter(imgs, gen, jitter)
    T = torch.from_numpy(store.T_world_cam[trip]).double()                    # B, 3, 4, 4
    # Target-camera points to source-camera points, per source.
    T_src_tgt = torch.linalg.inv(T[:, 1:]) @ T[:, :1]
    image = imgs[:, 0].to(device).contiguous(memory_format=memory_format)
    sources = imgs[:, 1:].to(device)
    if memory_format == torch.channels_last:    # each sources[:, k] (B, 3, H, W) is NHWC
        sources = sources.permute(0, 1, 3, 4, 2).contiguous().permute(0, 1, 4, 2, 3)
    else:
        sources = sources.contiguous()
    return {"image": image, "sources": sources,
            "mask": torch.from_numpy(store.mask[trip[:, 0]]).float()[:, None].to(device),
            "K": torch.from_numpy(store.K[trip[:, 0]]).to(device),
            "T_src_tgt": T_src_tgt.float().to(device)}
