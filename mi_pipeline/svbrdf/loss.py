"""The paper's training loss (section 4), masked by coverage.

    L = a_b (L1_FLIP(basecolor) + l_b LPIPS(basecolor)) + a_m L1(metallic) + a_r (L1(roughness) + l_r LPIPS(roughness))

with a_b = 1, a_m = 2, a_r = 0.5, l_b = l_r = 0.5. An optional term a_r s_r (1 - SSIM(roughness))
(``ssim_r``, 0 by default, so the default is the paper's loss) is our addition: a structural term
that can stand in for the roughness LPIPS when no LPIPS weights are on disk. L1_FLIP is the L1 distance in FLIP's YCxCz
opponent colour space (Andersson et al. 2020), divided by 100 so that it is on the [0, 1]
scale of the other terms (white is Y = 100 there). LPIPS runs only when its backbone and
linear-layer weights are on disk (nothing is downloaded); otherwise its terms are disabled and
:meth:`SVBRDFLoss.loss_terms` says so.

Tensors are (B, 5, H, W) in [0, 1]: sRGB-encoded basecolor (3), roughness, metallic (see
svbrdf/inputs.py); masks are (B, 1, H, W), 1 where a pixel counts.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional as F

# Linear sRGB -> CIE XYZ (D65) as FLIP writes it, and the XYZ of linear white (1, 1, 1).
_RGB2XYZ = torch.tensor(
    [
        [10135552 / 24577794, 8788810 / 24577794, 4435075 / 24577794],
        [2613072 / 12288897, 8788810 / 12288897, 887015 / 12288897],
        [1425312 / 73733382, 8788810 / 73733382, 70074185 / 73733382],
    ],
    dtype=torch.float64,
)
_WHITE = _RGB2XYZ.sum(dim=1)
FLIP_SCALE = 100.0
METAL_LOSSES = ("l1", "l2", "logmse")
# logmse: the squared-error floor (a sample's metallic PSNR is capped at 40 dB) and the divisor that
# makes its gradient equal the l2 term's at a sample MSE of 0.1 (d/dmse ln(mse) / 10 = 1 there).
_LOGMSE_EPS, _LOGMSE_SCALE = 1e-4, 10.0


def srgb_to_linear_t(x: torch.Tensor) -> torch.Tensor:
    """Differentiable sRGB decode of values in [0, 1] (clamped first)."""
    x = x.clamp(0.0, 1.0)
    return torch.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def linrgb_to_ycxcz(rgb: torch.Tensor) -> torch.Tensor:
    """(B, 3, H, W) linear sRGB -> (B, 3, H, W) FLIP YCxCz: Y = 116 y/yn - 16, Cx = 500 (x/xn - y/yn),
    Cz = 200 (y/yn - z/zn); white -> (100, 0, 0), black -> (-16, 0, 0). Affine, so invertible."""
    m = (_RGB2XYZ / _WHITE[:, None]).to(rgb)  # XYZ already divided by the reference white
    xyz = torch.einsum("ij,bjhw->bihw", m, rgb)
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    return torch.stack([116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)], dim=1)


def ycxcz_to_linrgb(ycc: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`linrgb_to_ycxcz`: (B, 3, H, W) YCxCz -> linear sRGB."""
    y = (ycc[:, 0] + 16.0) / 116.0
    x = ycc[:, 1] / 500.0 + y
    z = y - ycc[:, 2] / 200.0
    m = torch.linalg.inv(_RGB2XYZ / _WHITE[:, None]).to(ycc)
    return torch.einsum("ij,bjhw->bihw", m, torch.stack([x, y, z], dim=1))


def _masked_sums(x: torch.Tensor, mask: torch.Tensor, weight: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
    """(B,) weighted sums of (B, C, H, W) ``x`` over each sample's pixels in ``mask``, and (B,) the weights' sums."""
    m = mask.to(x.dtype).expand_as(x)
    if weight is not None:
        m = m * weight
    return (x * m).flatten(1).sum(1), m.flatten(1).sum(1)


def masked_mean(x: torch.Tensor, mask: torch.Tensor, weight: torch.Tensor | None = None) -> torch.Tensor:
    """Mean of (B, C, H, W) ``x`` over pixels where (B, 1, H, W) ``mask`` is set (0 if none are),
    each pixel weighted by ``weight`` (broadcastable to ``x``) when given."""
    num, den = _masked_sums(x, mask, weight)
    return num.sum() / den.sum().clamp_min(1.0)


def gradient_l1(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean L1 distance between the horizontal and vertical finite differences of (B, C, H, W)
    ``a`` and ``b``, over the pixel pairs whose two pixels are both in (B, 1, H, W) ``mask``."""
    total = a.new_zeros(())
    for dim in (-1, -2):
        n = a.shape[dim] - 1
        da, db = a.diff(dim=dim), b.diff(dim=dim)
        both = mask.narrow(dim, 0, n) * mask.narrow(dim, 1, n)
        total = total + masked_mean((da - db).abs(), both)
    return 0.5 * total


def ssim_map(a: torch.Tensor, b: torch.Tensor, window: int = 7, c1: float = 1e-4, c2: float = 9e-4) -> torch.Tensor:
    """(B, C, H, W) SSIM map of images in [0, 1] with a ``window`` x ``window`` uniform window,
    as skimage's default (data range 1, sample covariances); borders are reflect-padded."""
    pad = window // 2
    n = window * window
    cov_norm = n / (n - 1)

    def mean(x: torch.Tensor) -> torch.Tensor:
        return F.avg_pool2d(F.pad(x, (pad, pad, pad, pad), mode="reflect"), window, stride=1)

    mu_a, mu_b = mean(a), mean(b)
    var_a = cov_norm * (mean(a * a) - mu_a * mu_a)
    var_b = cov_norm * (mean(b * b) - mu_b * mu_b)
    cov = cov_norm * (mean(a * b) - mu_a * mu_b)
    return ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a * mu_a + mu_b * mu_b + c1) * (var_a + var_b + c2))


# ---- LPIPS, torchvision-free -------------------------------------------------------------

# Backbone layers as torchvision numbers them: (index, in, out, kernel, stride, padding);
# "M" is a max-pool, "T" marks a tapped ReLU output.
_NETS = {
    "alex": {
        "layers": [(0, 3, 64, 11, 4, 2), "T", ("M", 3), (3, 64, 192, 5, 1, 2), "T", ("M", 3),
                   (6, 192, 384, 3, 1, 1), "T", (8, 384, 256, 3, 1, 1), "T", (10, 256, 256, 3, 1, 1), "T"],
        "file": "alexnet-owt-7be5be79.pth",
    },
    "vgg": {
        "layers": [(0, 3, 64, 3, 1, 1), (2, 64, 64, 3, 1, 1), "T", ("M", 2),
                   (5, 64, 128, 3, 1, 1), (7, 128, 128, 3, 1, 1), "T", ("M", 2),
                   (10, 128, 256, 3, 1, 1), (12, 256, 256, 3, 1, 1), (14, 256, 256, 3, 1, 1), "T", ("M", 2),
                   (17, 256, 512, 3, 1, 1), (19, 512, 512, 3, 1, 1), (21, 512, 512, 3, 1, 1), "T", ("M", 2),
                   (24, 512, 512, 3, 1, 1), (26, 512, 512, 3, 1, 1), (28, 512, 512, 3, 1, 1), "T"],
        "file": "vgg16-397923af.pth",
    },
}


class LPIPS(nn.Module):
    """LPIPS (Zhang et al. 2018) with an AlexNet or VGG16 backbone, frozen.

    forward(a, b, mask): (B, 3, H, W) in [-1, 1] and optional (B, 1, H, W) mask -> scalar distance,
    each layer's distance map averaged over the mask resized to that layer.
    """

    def __init__(self, net: str = "alex") -> None:
        super().__init__()
        if net not in _NETS:
            raise ValueError(f"unknown LPIPS backbone {net!r}; known: {', '.join(_NETS)}")
        self.net = net
        self.features = nn.ModuleDict()
        self.plan: list[tuple[str, object]] = []
        taps: list[int] = []
        last = 3
        for layer in _NETS[net]["layers"]:
            if layer == "T":
                self.plan.append(("tap", None))
                taps.append(last)
            elif layer[0] == "M":
                self.plan.append(("pool", layer[1]))
            else:
                i, cin, cout, k, s, p = layer
                self.features[str(i)] = nn.Conv2d(cin, cout, k, stride=s, padding=p)
                self.plan.append(("conv", str(i)))
                last = cout
        self.lins = nn.ModuleList(nn.Conv2d(c, 1, 1, bias=False) for c in taps)
        self.register_buffer("shift", torch.tensor([-0.030, -0.088, -0.188]).view(1, 3, 1, 1))
        self.register_buffer("scale", torch.tensor([0.458, 0.448, 0.450]).view(1, 3, 1, 1))
        self.requires_grad_(False)

    def _taps(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = (x - self.shift) / self.scale
        out = []
        for kind, arg in self.plan:
            if kind == "conv":
                x = F.relu(self.features[arg](x))
            elif kind == "pool":
                x = F.max_pool2d(x, arg, 2)
            else:
                out.append(x)
        return out

    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        total = a.new_zeros(())
        for lin, fa, fb in zip(self.lins, self._taps(a), self._taps(b)):
            # Unit-normalize along channels, weight squared differences by the linear layer.
            fa = fa / (fa.pow(2).sum(1, keepdim=True).sqrt() + 1e-10)
            fb = fb / (fb.pow(2).sum(1, keepdim=True).sqrt() + 1e-10)
            d = lin((fa - fb) ** 2)
            if mask is None:
                total = total + d.mean()
            else:
                m = F.interpolate(mask.to(d.dtype), size=d.shape[-2:], mode="area")
                total = total + (d * m).sum() / m.sum().clamp_min(1e-6)
        return total


def _read_state(path: Path) -> dict[str, torch.Tensor]:
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        return load_file(str(path))
    return torch.load(str(path), map_location="cpu", weights_only=True)


def lpips_paths(net: str = "alex") -> tuple[Path | None, Path | None]:
    """Where LPIPS weights are looked for: (backbone, linear layers); None where nothing is found.

    Backbone: $MI_PIPELINE_LPIPS_WEIGHTS, else ~/.cache/torch/hub/checkpoints/<torchvision file>
    (torchvision key names, .pth or .safetensors). Linear layers: $MI_PIPELINE_LPIPS_LIN, else the
    installed ``lpips`` package's weights/v0.1/<net>.pth (located without importing it).
    """
    env = os.environ.get("MI_PIPELINE_LPIPS_WEIGHTS")
    backbone = Path(env) if env else Path.home() / ".cache/torch/hub/checkpoints" / _NETS[net]["file"]
    env_lin = os.environ.get("MI_PIPELINE_LPIPS_LIN")
    if env_lin:
        lin = Path(env_lin)
    else:
        spec = importlib.util.find_spec("lpips")
        lin = Path(spec.origin).parent / "weights/v0.1" / f"{net}.pth" if spec and spec.origin else None
    return (backbone if backbone.is_file() else None, lin if lin is not None and lin.is_file() else None)


def load_lpips(net: str = "alex") -> tuple[LPIPS | None, str]:
    """An LPIPS module from local weights, or (None, reason) when they are not all on disk."""
    backbone, lin = lpips_paths(net)
    if backbone is None:
        return None, (f"LPIPS disabled: no {net} backbone weights (set MI_PIPELINE_LPIPS_WEIGHTS or put "
                      f"{_NETS[net]['file']} in ~/.cache/torch/hub/checkpoints)")
    if lin is None:
        return None, "LPIPS disabled: no linear-layer weights (install lpips or set MI_PIPELINE_LPIPS_LIN)"
    model = LPIPS(net)
    state = _read_state(backbone)
    feats = {k.removeprefix("features."): v for k, v in state.items() if k.startswith("features.")}
    lins = {k.replace("lin", "", 1).replace(".model.1", ""): v for k, v in _read_state(lin).items()}
    try:
        model.features.load_state_dict(feats, strict=True)
        model.lins.load_state_dict(lins, strict=True)
    except RuntimeError as e:
        return None, f"LPIPS disabled: weights {backbone} / {lin} do not fit {net}: {str(e).splitlines()[0]}"
    return model.eval(), f"LPIPS enabled ({net}: {backbone}, {lin})"


class SVBRDFLoss(nn.Module):
    """The paper's weighted loss; forward(pred, target, mask) -> (total, {term: value})."""

    def __init__(
        self,
        alpha_b: float = 1.0,
        alpha_m: float = 2.0,
        alpha_r: float = 0.5,
        lambda_b: float = 0.5,
        lambda_r: float = 0.5,
        lpips: LPIPS | None | str = "auto",
        ssim_r: float = 0.0,
        grad_r: float = 0.0,
        metal_weight: float = 0.0,
        metal_loss: str = "l1",
    ) -> None:
        """``lpips``: "auto" loads it from disk when present, None disables it, or pass a module.
        ``ssim_r``: weight of the (1 - SSIM) roughness term relative to a_r (0 disables it).
        ``grad_r``: weight, relative to a_r, of the L1 distance between the roughness maps'
        finite differences (an edge-aware term: a map flattened to its mean pays for every
        edge it lacks); 0 disables it. ``metal_weight``: metal pixels (target metallic >= 0.5)
        count 1 + metal_weight times in the metallic term, against their scarcity (0: the paper's).
        ``metal_loss``: "l1" (the paper's); "l2", the squared error (Brier score): a proper
        scoring rule, so an uncertain pixel is predicted at its probability of being metal
        rather than at the median class (0 when metals are scarce), which minimises the pooled
        MSE of all pixels; or "logmse", the mean over samples of ln(sample MSE + 1e-4) / 10: the
        per-view metric itself (a view's PSNR is -10 log10 of its MSE, and tables average views),
        so a sample with little metal, where a soft probability costs most dB, weighs most."""
        super().__init__()
        if metal_loss not in METAL_LOSSES:
            raise ValueError(f"unknown metal loss {metal_loss!r}; known: {', '.join(METAL_LOSSES)}")
        self.metal_loss, self.metal_term = metal_loss, f"metallic_{metal_loss}"
        self.alpha_b, self.alpha_m, self.alpha_r = alpha_b, alpha_m, alpha_r
        self.lambda_b, self.lambda_r, self.ssim_r = lambda_b, lambda_r, ssim_r
        self.grad_r, self.metal_weight = grad_r, metal_weight
        if lpips == "auto":
            lpips, self.lpips_status = load_lpips()
        else:
            self.lpips_status = "LPIPS enabled (module given)" if lpips is not None else "LPIPS disabled (by caller)"
        self.lpips = lpips

    def loss_terms(self) -> dict[str, float | None]:
        """Effective weight of every term in the total; None for a disabled term (LPIPS without weights)."""
        on = self.lpips is not None
        return {
            "basecolor_flip_l1": self.alpha_b,
            "basecolor_lpips": self.alpha_b * self.lambda_b if on else None,
            self.metal_term: self.alpha_m,
            "roughness_l1": self.alpha_r,
            "roughness_lpips": self.alpha_r * self.lambda_r if on else None,
            "roughness_ssim": self.alpha_r * self.ssim_r if self.ssim_r > 0 else None,
            "roughness_grad_l1": self.alpha_r * self.grad_r if self.grad_r > 0 else None,
        }

    def _metal(self, pred: torch.Tensor, target: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
        """The metallic term of (B, 1, H, W) maps over (B, 1, H, W) mask ``m``."""
        weight = 1.0 + self.metal_weight * (target >= 0.5).to(pred.dtype)
        err = (pred - target).abs()
        if self.metal_loss == "l1":
            return masked_mean(err, m, weight)
        if self.metal_loss == "l2":
            return masked_mean(err**2, m, weight)
        # Each covered sample's weighted MSE (a crop without covered pixels has no view to score).
        num, den = _masked_sums(err**2, m, weight)
        mse = num[den > 0] / den[den > 0]
        return torch.log(mse + _LOGMSE_EPS).mean() / _LOGMSE_SCALE if len(mse) else err.sum() * 0.0

    def forward(
        self, pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """pred, target: (B, 5, H, W) in [0, 1]; mask: (B, 1, H, W) -> (scalar total, per-term values)."""
        m = mask.to(pred.dtype)
        # Uncovered pixels take the target's value, so they add nothing (LPIPS sees context too).
        pred = pred * m + target * (1.0 - m)
        pb, tb = pred[:, :3], target[:, :3]
        terms = {
            "basecolor_flip_l1": masked_mean(
                (linrgb_to_ycxcz(srgb_to_linear_t(pb)) - linrgb_to_ycxcz(srgb_to_linear_t(tb))).abs(), m
            ) / FLIP_SCALE,
            self.metal_term: self._metal(pred[:, 4:5], target[:, 4:5], m),
            "roughness_l1": masked_mean((pred[:, 3:4] - target[:, 3:4]).abs(), m),
        }
        if self.grad_r > 0:
            terms["roughness_grad_l1"] = gradient_l1(pred[:, 3:4], target[:, 3:4], m)
        if self.ssim_r > 0:
            terms["roughness_ssim"] = masked_mean(1.0 - ssim_map(pred[:, 3:4], target[:, 3:4]), m)
        if self.lpips is not None:
            terms["basecolor_lpips"] = self.lpips(pb * 2 - 1, tb * 2 - 1, m)
            rough_p, rough_t = pred[:, 3:4].expand(-1, 3, -1, -1), target[:, 3:4].expand(-1, 3, -1, -1)
            terms["roughness_lpips"] = self.lpips(rough_p * 2 - 1, rough_t * 2 - 1, m)
        weights = self.loss_terms()
        total = sum(weights[k] * v for k, v in terms.items())
        return total, terms
