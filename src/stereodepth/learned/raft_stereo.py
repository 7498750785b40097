"""RAFT-Stereo (Lipson, Teed & Deng, "RAFT-Stereo: Multilevel Recurrent Field Transforms for Stereo Matching",
3DV 2021, doi:10.1109/3DV53792.2021.00032).

Layout: that of the authors' code (princeton-vl/RAFT-Stereo, default arguments), so their checkpoints (saved from
DataParallel: strip ``module.``) load with ``strict=True``:

- ``fnet``: ``BasicEncoder`` (instance norm, 256 features at 1/2^n_downsample), shared by both views;
- ``cnet``: ``MultiBasicEncoder`` (batch norm) giving, at 1/4, 1/8 and 1/16 (``outputs08``, ``outputs16``,
  ``outputs32``), the initial hidden states (tanh) and the context (ReLU) of ``n_gru_layers`` GRUs;
- ``context_zqr_convs``: one 3x3 conv per GRU turning its context into the constant z, r, q gate inputs;
- a 1-D correlation pyramid: ``C(y, x, x') = <f_L(y, x), f_R(y, x')> / sqrt(256)``, pooled by 2 along x'
  ``corr_levels - 1`` times, looked up at ``x - d + [-r, r]`` by linear interpolation (``corr_radius`` r);
- ``update_block``: ``BasicMultiUpdateBlock`` (motion ``encoder``, ``gru08``/``gru16``/``gru32`` ConvGRUs coupled
  across scales, ``flow_head``, ``mask`` for the convex upsampling);
- ``iters`` updates ``d <- d + delta``; every iterate is upsampled (convex combination of 3x3 coarse neighbours,
  weights from ``mask``) to full resolution. The network's "flow" is ``-disparity``; :meth:`RAFTStereo.forward`
  returns disparities (positive, left view reference).

Inputs are RGB scaled to ``2 I / 255 - 1`` (done by :mod:`stereodepth.learned.network_method`, not here).
"""

from __future__ import annotations

from dataclasses import dataclass

from .extra import require_torch

torch = require_torch("RAFT-Stereo")
nn = torch.nn
F = torch.nn.functional


@dataclass(frozen=True)
class RAFTStereoConfig:
    """The arguments of the authors' code (their defaults)."""

    hidden_dims: tuple[int, int, int] = (128, 128, 128)
    corr_levels: int = 4
    corr_radius: int = 4
    n_downsample: int = 2
    n_gru_layers: int = 3
    context_norm: str = "batch"
    slow_fast_gru: bool = False


def _norm(kind: str, planes: int):
    if kind == "batch":
        return nn.BatchNorm2d(planes)
    if kind == "instance":
        return nn.InstanceNorm2d(planes)
    if kind == "group":
        return nn.GroupNorm(planes // 8, planes)
    return nn.Sequential()


class ResidualBlock(nn.Module):
    """Two 3x3 conv-norm-ReLU; a strided or widening block has a 1x1 ``downsample`` with ``norm3``."""

    def __init__(self, in_planes: int, planes: int, norm_fn: str, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_planes, planes, 3, padding=1, stride=stride)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1)
        self.relu = nn.ReLU(inplace=True)
        self.norm1, self.norm2 = _norm(norm_fn, planes), _norm(norm_fn, planes)
        if stride == 1 and in_planes == planes:
            self.downsample = None
        else:
            self.norm3 = _norm(norm_fn, planes)
            self.downsample = nn.Sequential(nn.Conv2d(in_planes, planes, 1, stride=stride), self.norm3)

    def forward(self, x):
        y = self.relu(self.norm1(self.conv1(x)))
        y = self.relu(self.norm2(self.conv2(y)))
        if self.downsample is not None:
            x = self.downsample(x)
        return self.relu(x + y)


class _Trunk(nn.Module):
    """conv1 (7x7) + norm1 + layer1..layer3 of both encoders; strides from ``downsample`` (1/2^downsample)."""

    def __init__(self, norm_fn: str, downsample: int):
        super().__init__()
        self.norm_fn = norm_fn
        self.conv1 = nn.Conv2d(3, 64, 7, stride=1 + (downsample > 2), padding=3)
        self.norm1 = _norm(norm_fn, 64)
        self.relu1 = nn.ReLU(inplace=True)
        self.in_planes = 64
        self.layer1 = self._make_layer(64, 1)
        self.layer2 = self._make_layer(96, 1 + (downsample > 1))
        self.layer3 = self._make_layer(128, 1 + (downsample > 0))

    def _make_layer(self, dim: int, stride: int) -> nn.Sequential:
        layers = (ResidualBlock(self.in_planes, dim, self.norm_fn, stride), ResidualBlock(dim, dim, self.norm_fn, 1))
        self.in_planes = dim
        return nn.Sequential(*layers)

    def trunk(self, x):
        return self.layer3(self.layer2(self.layer1(self.relu1(self.norm1(self.conv1(x))))))

    def _init(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, (nn.BatchNorm2d, nn.InstanceNorm2d, nn.GroupNorm)):
                if m.weight is not None:
                    nn.init.constant_(m.weight, 1)
                    nn.init.constant_(m.bias, 0)


class BasicEncoder(_Trunk):
    """Feature encoder: trunk + ``conv2`` (1x1, 128 -> output_dim)."""

    def __init__(self, output_dim: int = 128, norm_fn: str = "batch", downsample: int = 3):
        super().__init__(norm_fn, downsample)
        self.conv2 = nn.Conv2d(128, output_dim, 1)
        self._init()

    def forward(self, x):
        return self.conv2(self.trunk(x))


class MultiBasicEncoder(_Trunk):
    """Context encoder: trunk at 1/2^downsample, ``layer4``/``layer5`` (stride 2) and per-output heads."""

    def __init__(self, output_dim, norm_fn: str = "batch", downsample: int = 3):
        super().__init__(norm_fn, downsample)
        self.layer4 = self._make_layer(128, 2)
        self.layer5 = self._make_layer(128, 2)
        self.outputs08 = nn.ModuleList(nn.Sequential(ResidualBlock(128, 128, norm_fn, 1),
                                                     nn.Conv2d(128, dim[2], 3, padding=1)) for dim in output_dim)
        self.outputs16 = nn.ModuleList(nn.Sequential(ResidualBlock(128, 128, norm_fn, 1),
                                                     nn.Conv2d(128, dim[1], 3, padding=1)) for dim in output_dim)
        self.outputs32 = nn.ModuleList(nn.Conv2d(128, dim[0], 3, padding=1) for dim in output_dim)
        self._init()

    def forward(self, x, num_layers: int = 3):
        x = self.trunk(x)
        out = [[f(x) for f in self.outputs08]]
        if num_layers > 1:
            y = self.layer4(x)
            out.append([f(y) for f in self.outputs16])
            if num_layers > 2:
                z = self.layer5(y)
                out.append([f(z) for f in self.outputs32])
        return out


class ConvGRU(nn.Module):
    """``z = s(W_z [h, x] + c_z)``, ``r = s(W_r [h, x] + c_r)``, ``q = tanh(W_q [r h, x] + c_q)``,
    ``h <- (1 - z) h + z q``, with the context terms c from ``context_zqr_convs``."""

    def __init__(self, hidden_dim: int, input_dim: int, kernel_size: int = 3):
        super().__init__()
        p = kernel_size // 2
        self.convz = nn.Conv2d(hidden_dim + input_dim, hidden_dim, kernel_size, padding=p)
        self.convr = nn.Conv2d(hidden_dim + input_dim, hidden_dim, kernel_size, padding=p)
        self.convq = nn.Conv2d(hidden_dim + input_dim, hidden_dim, kernel_size, padding=p)

    def forward(self, h, cz, cr, cq, *x_list):
        x = torch.cat(x_list, dim=1)
        hx = torch.cat([h, x], dim=1)
        z = torch.sigmoid(self.convz(hx) + cz)
        r = torch.sigmoid(self.convr(hx) + cr)
        q = torch.tanh(self.convq(torch.cat([r * h, x], dim=1)) + cq)
        return (1 - z) * h + z * q


class BasicMotionEncoder(nn.Module):
    """Correlation features (1x1, 3x3 convs) and flow features (7x7, 3x3) -> 126 channels + the 2-channel flow."""

    def __init__(self, cfg: RAFTStereoConfig):
        super().__init__()
        cor_planes = cfg.corr_levels * (2 * cfg.corr_radius + 1)
        self.convc1 = nn.Conv2d(cor_planes, 64, 1, padding=0)
        self.convc2 = nn.Conv2d(64, 64, 3, padding=1)
        self.convf1 = nn.Conv2d(2, 64, 7, padding=3)
        self.convf2 = nn.Conv2d(64, 64, 3, padding=1)
        self.conv = nn.Conv2d(64 + 64, 128 - 2, 3, padding=1)

    def forward(self, flow, corr):
        cor = F.relu(self.convc2(F.relu(self.convc1(corr))))
        flo = F.relu(self.convf2(F.relu(self.convf1(flow))))
        out = F.relu(self.conv(torch.cat([cor, flo], dim=1)))
        return torch.cat([out, flow], dim=1)


class FlowHead(nn.Module):
    def __init__(self, input_dim: int = 128, hidden_dim: int = 256, output_dim: int = 2):
        super().__init__()
        self.conv1 = nn.Conv2d(input_dim, hidden_dim, 3, padding=1)
        self.conv2 = nn.Conv2d(hidden_dim, output_dim, 3, padding=1)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x):
        return self.conv2(self.relu(self.conv1(x)))


def _pool2x(x):
    return F.avg_pool2d(x, 3, stride=2, padding=1)


def _interp(x, dest):
    return F.interpolate(x, dest.shape[2:], mode="bilinear", align_corners=True)


class BasicMultiUpdateBlock(nn.Module):
    """The multilevel update: GRUs at 1/32, 1/16, 1/8 of the authors' naming (1/16, 1/8, 1/4 with n_downsample=2)."""

    def __init__(self, cfg: RAFTStereoConfig):
        super().__init__()
        hd, n = cfg.hidden_dims, cfg.n_gru_layers
        self.n_gru_layers = n
        self.encoder = BasicMotionEncoder(cfg)
        self.gru08 = ConvGRU(hd[2], 128 + hd[1] * (n > 1))
        self.gru16 = ConvGRU(hd[1], hd[0] * (n == 3) + hd[2])
        self.gru32 = ConvGRU(hd[0], hd[1])
        self.flow_head = FlowHead(hd[2], hidden_dim=256, output_dim=2)
        factor = 2 ** cfg.n_downsample
        self.mask = nn.Sequential(nn.Conv2d(hd[2], 256, 3, padding=1), nn.ReLU(inplace=True),
                                  nn.Conv2d(256, factor ** 2 * 9, 1, padding=0))

    def forward(self, net, inp, corr, flow, iter08=True, iter16=True, iter32=True):
        n = self.n_gru_layers
        if iter32:
            net[2] = self.gru32(net[2], *inp[2], _pool2x(net[1]))
        if iter16:
            if n > 2:
                net[1] = self.gru16(net[1], *inp[1], _pool2x(net[0]), _interp(net[2], net[1]))
            else:
                net[1] = self.gru16(net[1], *inp[1], _pool2x(net[0]))
        if iter08:
            motion = self.encoder(flow, corr)
            if n > 1:
                net[0] = self.gru08(net[0], *inp[0], motion, _interp(net[1], net[0]))
            else:
                net[0] = self.gru08(net[0], *inp[0], motion)
        delta = self.flow_head(net[0])
        mask = 0.25 * self.mask(net[0])
        return net, mask, delta


class CorrPyramid1D:
    """All-pairs 1-D correlation along rows and its pooled levels; :meth:`lookup` samples ``2r + 1`` values
    around a position per level (linear interpolation, zero outside the row)."""

    def __init__(self, fmap1, fmap2, num_levels: int = 4, radius: int = 4):
        b, d, h, w = fmap1.shape
        corr = torch.einsum("bdhw,bdhv->bhwv", fmap1, fmap2) / d ** 0.5
        corr = corr.reshape(b * h * w, 1, 1, w)
        self.shape, self.radius, self.levels = (b, h, w), radius, [corr]
        for _ in range(num_levels - 1):
            corr = F.avg_pool2d(corr, [1, 2], stride=[1, 2])
            self.levels.append(corr)

    def lookup(self, x):
        """``x``: (B, 1, H, W) matching column in the right view -> (B, levels * (2r + 1), H, W)."""
        b, h, w = self.shape
        r = self.radius
        dx = torch.linspace(-r, r, 2 * r + 1, device=x.device, dtype=x.dtype)
        out = []
        for i, corr in enumerate(self.levels):
            width = corr.shape[-1]
            xs = x.permute(0, 2, 3, 1).reshape(b * h * w, 1, 1, 1) / 2 ** i + dx.view(1, 1, -1, 1)
            gx = 2 * xs / max(width - 1, 1) - 1
            grid = torch.cat([gx, torch.zeros_like(gx)], dim=-1)  # (N, 1, 2r+1, 2)
            sampled = F.grid_sample(corr, grid, align_corners=True)  # (N, 1, 1, 2r+1)
            out.append(sampled.view(b, h, w, -1))
        return torch.cat(out, dim=-1).permute(0, 3, 1, 2).contiguous().float()


def convex_upsample(flow, mask, factor: int):
    """Upsample (B, C, H, W) by ``factor``: each fine pixel a softmax-weighted mix of its 3x3 coarse neighbours."""
    b, c, h, w = flow.shape
    mask = torch.softmax(mask.view(b, 1, 9, factor, factor, h, w), dim=2)
    up = F.unfold(factor * flow, [3, 3], padding=1).view(b, c, 9, 1, 1, h, w)
    up = torch.sum(mask * up, dim=2).permute(0, 1, 4, 2, 5, 3)
    return up.reshape(b, c, factor * h, factor * w)


def raft_bytes(height: int, width: int, downsample: int = 2) -> float:
    """Peak memory of RAFT-Stereo inference (bytes, float32): the correlation pyramid (about 2 H' W'^2 floats at
    1/2^downsample) and the encoders' features (about 600 floats per coarse pixel)."""
    hh, ww = height / 2 ** downsample, width / 2 ** downsample
    return 4.0 * (2 * hh * ww * ww + 600 * hh * ww + 64 * height * width)


class RAFTStereo(nn.Module):
    """RAFT-Stereo; ``forward(left, right, iters=32)`` -> disparity (B, H, W) of the last iterate, or in training
    mode the list of all ``iters`` full-resolution iterates (for the sequence loss).

    Parameters:
        cfg: the architecture arguments (:class:`RAFTStereoConfig`, the authors' defaults).
        iters: default number of update iterations (32 at test time in the paper; 22 in training).
    """

    def __init__(self, cfg: RAFTStereoConfig | None = None, iters: int = 32):
        super().__init__()
        self.cfg = cfg = cfg or RAFTStereoConfig()
        self.iters = iters
        hd = list(cfg.hidden_dims)
        self.cnet = MultiBasicEncoder(output_dim=[hd, hd], norm_fn=cfg.context_norm, downsample=cfg.n_downsample)
        self.update_block = BasicMultiUpdateBlock(cfg)
        self.context_zqr_convs = nn.ModuleList(nn.Conv2d(hd[i], hd[i] * 3, 3, padding=1)
                                               for i in range(cfg.n_gru_layers))
        self.fnet = BasicEncoder(output_dim=256, norm_fn="instance", downsample=cfg.n_downsample)

    def forward(self, left, right, iters: int | None = None, progress=None):
        """Disparity of the pair after ``iters`` updates (None = :attr:`iters`); ``progress(done, iters)`` is called
        after each update when given (the CLI's progress bar)."""
        cfg, iters = self.cfg, iters or self.iters
        n = cfg.n_gru_layers
        ctx = self.cnet(left, num_layers=n)
        net = [torch.tanh(x[0]) for x in ctx]
        inp = [torch.relu(x[1]) for x in ctx]
        inp = [list(conv(i).split(conv.out_channels // 3, dim=1)) for i, conv in zip(inp, self.context_zqr_convs)]
        fmaps = self.fnet(torch.cat([left, right], dim=0)).float()
        fmap1, fmap2 = fmaps.split(left.shape[0], dim=0)
        corr = CorrPyramid1D(fmap1, fmap2, cfg.corr_levels, cfg.corr_radius)
        b, _, h, w = net[0].shape
        x0 = torch.arange(w, dtype=torch.float32, device=left.device).view(1, 1, 1, w).expand(b, 1, h, w)
        x1 = x0.clone()
        factor = 2 ** cfg.n_downsample
        preds = []
        for it in range(iters):
            x1 = x1.detach()
            feats = corr.lookup(x1)
            flow = torch.cat([x1 - x0, torch.zeros_like(x1)], dim=1)
            if n == 3 and cfg.slow_fast_gru:
                net = self.update_block(net, inp, None, None, iter32=True, iter16=False, iter08=False)[0]
            if n >= 2 and cfg.slow_fast_gru:
                net = self.update_block(net, inp, None, None, iter32=n == 3, iter16=True, iter08=False)[0]
            net, mask, delta = self.update_block(net, inp, feats, flow, iter32=n == 3, iter16=n >= 2)
            x1 = x1 + delta[:, :1]  # the vertical flow is forced to 0
            if self.training or it == iters - 1:
                preds.append(-convex_upsample(x1 - x0, mask, factor)[:, 0])
            if progress is not None:
                progress(it + 1, iters)
        return preds if self.training else preds[-1]
