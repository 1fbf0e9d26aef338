"""The DRACO network: a ResNet encoder, a depth/mask decoder and a NOCS decoder.

Paper Sec. IV: a fully convolutional encoder (ResNet-50 in the paper),
decoders of four up-convolution blocks (two convolutions with ELU and
instance normalisation each) with skip connections from the encoder; a depth
head, a mask head and a parallel NOCS branch. As in the authors' code, depth
and mask share one decoder trunk with separate heads, skips are added
through 1x1 projections, and depth = d_min + (d_max - d_min) * sigmoid.
Weights cannot be downloaded here: the ResNet starts from scratch; the MobileNetV2
encoder (NetConfig.encoder) can start from the ImageNet weights one package ships inside
its wheel (train.imagenet).

Shapes: image (B, 3, H, W) in [0, 1] -> depth (B, 1, H, W), mask (B, 1, H, W)
probabilities, nocs (B, 3, H, W) in [0, 1]. Any H, W (decoders resize to
each skip's size).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
import torch.nn as nn
import torch.nn.functional as F

from . import ENCODERS


@dataclass
class NetConfig:
    """Network defaults, sized for training on a 2-core CPU."""

    encoder: str = "resnet"         # "resnet" or "mobilenetv2" (Sandler et al., CVPR 2018)
    depth: int = 18                 # ResNet depth: 18 or 34 (basic blocks), 50 (bottleneck)
    width: int = 32                 # channels of the first stage (64 = the standard ResNet)
    decoder_width: int = 16         # channels of the decoders' finest block (32 costs
                                    # twice the time of the whole net at 128x128)
    depth_range: tuple[float, float] = (0.5, 5.0)   # metres / scene units of the depth head
    nocs_decoder: bool = True       # the parallel NOCS branch (trained in stage 2)
    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)  # input normalisation
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


_LAYERS = {18: ("basic", (2, 2, 2, 2)), 34: ("basic", (3, 4, 6, 3)),
           50: ("bottleneck", (3, 4, 6, 3))}


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.short = None if stride == 1 and cin == cout else nn.Sequential(
            nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.short is None else self.short(x)))


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, cin: int, cmid: int, stride: int = 1):
        super().__init__()
        cout = cmid * 4
        self.body = nn.Sequential(
            nn.Conv2d(cin, cmid, 1, bias=False), nn.BatchNorm2d(cmid), nn.ReLU(inplace=True),
            nn.Conv2d(cmid, cmid, 3, stride, 1, bias=False), nn.BatchNorm2d(cmid),
            nn.ReLU(inplace=True), nn.Conv2d(cmid, cout, 1, bias=False), nn.BatchNorm2d(cout))
        self.short = None if stride == 1 and cin == cout else nn.Sequential(
            nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        return F.relu(self.body(x) + (x if self.short is None else self.short(x)))


class Encoder(nn.Module):
    """ResNet trunk; returns the features at strides 2, 4, 8, 16, 32."""

    def __init__(self, depth: int = 18, width: int = 32):
        super().__init__()
        kind, layers = _LAYERS[depth]
        block = BasicBlock if kind == "basic" else Bottleneck
        self.stem = nn.Sequential(nn.Conv2d(3, width, 7, 2, 3, bias=False),
                                  nn.BatchNorm2d(width), nn.ReLU(inplace=True))
        self.pool = nn.MaxPool2d(3, 2, 1)
        stages, cin = [], width
        self.channels = [width]
        for i, n in enumerate(layers):
            c = width * 2 ** i
            blocks = []
            for j in range(n):
                blocks.append(block(cin, c, 2 if (j == 0 and i > 0) else 1))
                cin = c * block.expansion
            stages.append(nn.Sequential(*blocks))
            self.channels.append(cin)
        self.stages = nn.ModuleList(stages)

    def forward(self, x) -> list[torch.Tensor]:
        f = [self.stem(x)]
        y = self.pool(f[0])
        for stage in self.stages:
            y = stage(y)
            f.append(y)
        return f


def _conv_bn(cin: int, cout: int, k: int, stride: int = 1, groups: int = 1,
             act: bool = True) -> list[nn.Module]:
    layers = [nn.Conv2d(cin, cout, k, stride, k // 2, groups=groups, bias=False),
              nn.BatchNorm2d(cout)]
    return layers + [nn.ReLU6(inplace=True)] if act else layers


class InvertedResidual(nn.Module):
    """MobileNetV2's block: 1x1 expansion (skipped when t = 1), 3x3 depthwise, linear 1x1
    projection; a residual where shape allows. Laid out as ``conv.<i>`` so that the common
    ImageNet state dicts of MobileNetV2 load as they are."""

    def __init__(self, cin: int, cout: int, stride: int, t: int):
        super().__init__()
        hidden = cin * t
        expand = _conv_bn(cin, hidden, 1) if t != 1 else []
        self.conv = nn.Sequential(*expand, *_conv_bn(hidden, hidden, 3, stride, hidden),
                                  *_conv_bn(hidden, cout, 1, act=False))
        self.residual = stride == 1 and cin == cout

    def forward(self, x):
        return x + self.conv(x) if self.residual else self.conv(x)


# (expansion t, channels c, blocks n, first stride s) of MobileNetV2 at width 1.
_MOBILENET_V2 = ((1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1),
                 (6, 160, 3, 2), (6, 320, 1, 1))


class MobileNetV2Encoder(nn.Module):
    """MobileNetV2 trunk (``features.0`` .. ``features.18``, the classifier left out);
    returns the features at strides 2, 4, 8, 16, 32: the last block of each stride, and at
    32 the final 1x1 convolution's 1280 channels."""

    def __init__(self):
        super().__init__()
        layers, strides, widths = [nn.Sequential(*_conv_bn(3, 32, 3, 2))], [2], [32]
        for t, c, n, s in _MOBILENET_V2:
            for j in range(n):
                layers.append(InvertedResidual(widths[-1], c, s if j == 0 else 1, t))
                strides.append(s if j == 0 else 1)
                widths.append(c)
        layers.append(nn.Sequential(*_conv_bn(widths[-1], 1280, 1)))
        strides.append(1)
        widths.append(1280)
        # The last layer before each downsampling, and the last of all.
        self.taps = [i for i in range(1, len(layers) - 1) if strides[i + 1] == 2] + \
            [len(layers) - 1]
        self.channels = [widths[i] for i in self.taps]
        self.features = nn.Sequential(*layers)

    def forward(self, x) -> list[torch.Tensor]:
        f = []
        for i, layer in enumerate(self.features):
            x = layer(x)
            if i in self.taps:
                f.append(x)
        return f


class InstanceNorm2d(nn.InstanceNorm2d):
    """nn.InstanceNorm2d (same parameters and state dict) whose output keeps a channels_last
    input's memory format. torch's instance norm returns NCHW whatever it is given; in a
    channels_last network the next convolution then gets one layout and its gradient the
    other, and the ELU backward between them runs a strided path several times slower
    (docs/RESULTS.md, training throughput)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = super().forward(x)
        if x.dim() == 4 and not x.is_contiguous() and \
                x.is_contiguous(memory_format=torch.channels_last):
            y = y.contiguous(memory_format=torch.channels_last)
        return y


class UpBlock(nn.Module):
    """Upsample to the skip's size, add the projected skip, two conv + IN + ELU."""

    def __init__(self, cin: int, cskip: int, cout: int):
        super().__init__()
        self.reduce = nn.Conv2d(cin, cout, 1)
        self.skip = nn.Conv2d(cskip, cout, 1) if cskip else None
        self.convs = nn.Sequential(
            nn.Conv2d(cout, cout, 3, 1, 1), InstanceNorm2d(cout, affine=True), nn.ELU(),
            nn.Conv2d(cout, cout, 3, 1, 1), InstanceNorm2d(cout, affine=True), nn.ELU())

    def forward(self, x, skip=None, size=None):
        size = skip.shape[-2:] if skip is not None else size
        x = F.interpolate(self.reduce(x), size=size, mode="bilinear", align_corners=False)
        if skip is not None and self.skip is not None:
            x = x + self.skip(skip)
        return self.convs(x)


class Decoder(nn.Module):
    """Four up-convolution blocks over encoder features (strides 32 -> 2), then full size."""

    def __init__(self, enc_channels: list[int], width: int):
        super().__init__()
        c = [width * 8, width * 4, width * 2, width]
        skips = [enc_channels[3], enc_channels[2], enc_channels[1], enc_channels[0]]
        cin = enc_channels[4]
        blocks = []
        for cout, cskip in zip(c, skips):
            blocks.append(UpBlock(cin, cskip, cout))
            cin = cout
        self.blocks = nn.ModuleList(blocks)
        self.final = UpBlock(cin, 0, width)   # stride 2 -> full resolution
        self.out_channels = width

    def forward(self, feats: list[torch.Tensor], size) -> torch.Tensor:
        x = feats[4]
        for block, skip in zip(self.blocks, (feats[3], feats[2], feats[1], feats[0])):
            x = block(x, skip)
        return self.final(x, size=size)


class DracoNet(nn.Module):
    """image (B, 3, H, W) in [0, 1] -> dict(depth, mask, mask_logits, nocs)."""

    def __init__(self, cfg: NetConfig | None = None):
        super().__init__()
        self.cfg = cfg or NetConfig()
        if self.cfg.encoder not in ENCODERS:
            raise ValueError(f"encoder: expected one of {ENCODERS}, got {self.cfg.encoder!r}")
        self.encoder = MobileNetV2Encoder() if self.cfg.encoder == "mobilenetv2" else \
            Encoder(self.cfg.depth, self.cfg.width)
        ch = self.encoder.channels
        self.trunk = Decoder(ch, self.cfg.decoder_width)
        self.depth_head = nn.Conv2d(self.trunk.out_channels, 1, 3, 1, 1)
        self.mask_head = nn.Conv2d(self.trunk.out_channels, 1, 3, 1, 1)
        self.nocs_decoder = Decoder(ch, self.cfg.decoder_width) if self.cfg.nocs_decoder \
            else None
        self.nocs_head = nn.Conv2d(self.cfg.decoder_width, 3, 3, 1, 1) if self.nocs_decoder \
            else None
        self.register_buffer("mean", torch.tensor(self.cfg.mean).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(self.cfg.std).view(1, 3, 1, 1))

    def forward(self, image: torch.Tensor, with_nocs: bool = True,
                nocs_trains_encoder: bool = False, with_depth: bool = True
                ) -> dict[str, torch.Tensor]:
        """with_nocs=False skips the NOCS branch (stage 1 does not train it);
        nocs_trains_encoder lets the NOCS branch's gradient reach the encoder;
        with_depth=False skips the depth/mask decoder (stage 2's neighbours need NOCS only;
        the decoder holds no running statistics, so skipping it changes nothing else).

        Under torch.autocast (the trainer's precision "bf16") the encoder and decoders run
        in bfloat16 and the heads in float32: depth drives the inverse warps, and bf16's
        8-bit mantissa would quantise a 2 m depth to 1.6 cm steps."""
        size = image.shape[-2:]
        feats = self.encoder((image - self.mean) / self.std)
        out = {}
        if with_depth:
            x = self.trunk(feats, size)
            depth, logits = self._heads(x, (self.depth_head, self.mask_head))
            lo, hi = self.cfg.depth_range
            out["depth"] = lo + (hi - lo) * torch.sigmoid(depth)
            out["mask_logits"] = logits
            out["mask"] = torch.sigmoid(logits)
        if self.nocs_decoder is not None and with_nocs:
            # Detached by default: only L_nocs trains the NOCS branch, and it
            # does not push the shared encoder (paper Sec. IV-B). The depth
            # decoder never sees L_nocs either way (N_depth uses detached depth).
            y = self.nocs_decoder(feats if nocs_trains_encoder else [f.detach() for f in feats],
                                  size)
            out["nocs"] = torch.sigmoid(self._heads(y, (self.nocs_head,))[0])
        return out

    def _heads(self, x: torch.Tensor, heads) -> list[torch.Tensor]:
        """The output convolutions, in float32 also under autocast. In training, heads of
        one input run as one convolution of their stacked filters (the same outputs; on
        the CPU a 16 -> 2 channel convolution costs what a 16 -> 1 does)."""
        kind = x.device.type
        if torch.is_autocast_enabled(kind):
            with torch.autocast(kind, enabled=False):
                return self._heads(x.float(), heads)
        if len(heads) == 1 or not self.training:
            return [h(x) for h in heads]
        w = torch.cat([h.weight for h in heads])
        b = torch.cat([h.bias for h in heads])
        h0 = heads[0]
        y = F.conv2d(x, w, b, h0.stride, h0.padding, h0.dilation, h0.groups)
        return list(y.split([h.out_channels for h in heads], 1))
