"""Sizes, priors and bounds of the NDM as one nested dataclass, saved inside checkpoints.

All lengths are in the NORMALISED frame (points centred and scaled isotropically into [-0.85, 0.85],
LV long axis = +z with the apex at negative z, LV->RV direction = +y). Angles in the config are degrees.

``NDMConfig.from_dict`` accepts a partial dict (missing keys keep their defaults) and rejects unknown
keys, naming the dotted path; ``to_dict`` gives plain lists/floats (JSON/YAML safe) and round-trips.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from ndm.anatomy import SURFACES

# Quaternion (w, x, y, z) of +90 degrees about z: the RV's local +x (septum -> free wall) maps to +y.
_RV_QUATERNION = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))


@dataclass
class EncoderConfig:
    """Point-transformer encoder. ``channels[0]`` is the full-resolution width; each further entry
    adds one transition-down block (subsampling by ``stride``) and one transformer block.
    ``n_points`` is the cloud size the data pipeline samples (the encoder itself accepts any N);
    ``use_views`` adds a one-hot view (sax, lax) to each point's features."""

    n_points: int = 1024
    channels: tuple[int, ...] = (32, 64, 128, 256)
    k: int = 16
    stride: int = 4
    use_views: bool = False


@dataclass
class GridConfig:
    """(u, v) sampling of the primitives. ``lv_n_u`` / ``rv_n_u`` are also the number U of knots at
    which the parameter functions are predicted. u ranges in degrees."""

    lv_n_u: int = 50
    lv_n_v: int = 100
    rv_n_u: int = 50
    rv_n_v: int = 100
    lv_u_range: tuple[float, float] = (-90.0, 30.0)
    rv_u_range: tuple[float, float] = (-90.0, 30.0)


FLOW_CONDITIONINGS = ("gate", "every_layer")
"""How the shape code enters a NODE velocity MLP (``FlowConfig.conditioning``)."""


@dataclass
class FlowConfig:
    """Conditional NODE local deformation (Neural Mesh Flow style), one per surface. ``init_std`` is the std
    of each velocity field's output weights (biases zero): small, so the flow stage starts near the
    primitive it refines (1e-3 moves points by ~0.1 % of the frame at initialisation). ``input_scale``
    multiplies the positions entering each velocity MLP (``ndm.model.flow.VelocityField``): the larger, the
    shorter the lengths over which the flow can bend. ``conditioning`` is how the shape code enters the velocity
    MLP (``FLOW_CONDITIONINGS``): "gate" gates the last hidden layer only (each subject's velocity a mix
    of ``hidden`` fixed fields; the default, and what checkpoints without the key were trained with), "every_layer"
    also shifts both hidden layers' pre-activations by linear functions of the code. ``data_widths`` (normalised
    units; empty: off, what checkpoints without the key were trained with): Gaussian kernel widths at which the
    velocity also reads the input cloud's points of its own surface (``ndm.model.flow.data_features``: the
    kernel-weighted mean offset to them and their kernel density, smooth in x), so the flow can follow the
    contours it is given rather than only the code's summary of them; ``data_grid`` nodes per axis of the lattice
    they are tabulated on once per cloud (``ndm.model.flow.feature_volume``)."""

    hidden: int = 64
    blocks: int = 2
    time: float = 0.2
    solver: str = "rk4"
    steps: int = 2
    adjoint: bool = False
    rtol: float = 1e-4
    atol: float = 1e-5
    init_std: float = 1e-3
    input_scale: float = 1.0
    conditioning: str = "gate"
    data_widths: tuple[float, ...] = ()
    data_grid: int = 32


@dataclass
class HeadConfig:
    """Parameter heads (MLPs from z) and the bounds of what they can output.

    Ratios a1, a2, a3 lie in ``prior * [1 - ratio_range, 1 + ratio_range]`` (sigmoid); the RV's
    a1_septal is ``a1 * f`` with the fraction f in ``f0 * [1 - ratio_range, 1 + ratio_range]``,
    f0 = prior a1_septal / prior a1; a0 in ``prior * [1 - a0_range, 1 + a0_range]`` (sigmoid); offsets exo, eyo in
    ``[-offset_max, offset_max]`` (tanh); centre in ``prior +- centre_max`` (tanh). ``init_std`` is the
    std of the heads' last-layer weights (biases zero), so the untrained model outputs the prior.
    Parameter functions of u are ``n_basis`` coefficients of a cosine basis over the knots (smooth in u).
    a3's knot values are additionally passed through ``ndm.model.primitive.monotone_height`` before the
    sigmoid, which limits how fast a3 may rise toward the base below the equator (u < 0) and fall above it,
    so that the row height a0 a3(u) sin u is strictly increasing in u (rows never fold over each other)."""

    hidden: int = 128
    n_basis: int = 8
    ratio_range: float = 0.6
    a0_range: float = 0.5
    offset_max: float = 0.3
    centre_max: float = 0.3
    init_std: float = 1e-3


@dataclass
class SurfacePrior:
    """Prior primitive of one surface (normalised units). ``a1_septal`` only for the RV (None for LV):
    negative, so that the septal half (cos v < 0) bulges toward the free wall (local +x) like the septum
    of the RV's crescent, which the LV epicardium pushes into the cavity. ``quaternion`` (w, x, y, z) is
    the canonical orientation of the surface's local axes."""

    centre: tuple[float, float, float]
    a0: float
    a1: float
    a2: float
    a3: float
    a1_septal: float | None = None
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


def _default_priors() -> dict[str, SurfacePrior]:
    """Mean shapes of the synthetic cohort's ground truth in the normalised frame (measured, rounded).

    The RV is a cup open at its base like the LV (u up to 30 degrees, where the crescent is widest): its
    seam (horns of the crescent) lies near y = 0.15, the free wall about 0.6 beyond it and the septum
    about 0.25 beyond it, both toward +y."""
    return {
        "lv_endo": SurfacePrior(centre=(0.0, -0.25, 0.29), a0=0.95, a1=0.43, a2=0.45, a3=1.0),
        "lv_epi": SurfacePrior(centre=(0.0, -0.25, 0.25), a0=1.0, a1=0.56, a2=0.6, a3=1.0),
        "rv": SurfacePrior(
            centre=(0.0, 0.15, 0.4), a0=0.6, a1=1.0, a2=1.18, a3=1.18, a1_septal=-0.4, quaternion=_RV_QUATERNION
        ),
    }


@dataclass
class NDMConfig:
    """Whole model configuration. Callers seed torch (``torch.manual_seed``) before ``NDM(config)``:
    the same seed gives the same weights."""

    latent: int = 256
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    flow: FlowConfig = field(default_factory=FlowConfig)
    heads: HeadConfig = field(default_factory=HeadConfig)
    priors: dict[str, SurfacePrior] = field(default_factory=_default_priors)
    global_deformation: bool = True  # False: the heads never run (Neural Mesh Flow from the prior primitive)
    rv_septal_power: float = 2.0  # p of the RV septum's profile cos v |cos v|^(p-1) (ndm.model.primitive); 1: before

    def __post_init__(self) -> None:
        missing = [s for s in SURFACES if s not in self.priors]
        if missing or set(self.priors) - set(SURFACES):
            raise ValueError(f"model priors must name exactly {', '.join(SURFACES)}; got {sorted(self.priors)}")
        if not 0 < self.heads.ratio_range < 1:  # a ratio must stay positive; ``monotone_height`` needs r < 1
            raise ValueError(f"model heads.ratio_range must be in (0, 1), got {self.heads.ratio_range}")
        for name in ("lv_u_range", "rv_u_range"):  # cos u > 0 off the poles: every row is a simple closed curve
            lo, hi = getattr(self.grid, name)
            if not -90.0 <= lo < hi <= 90.0:
                raise ValueError(f"model grid.{name} must satisfy -90 <= u_min < u_max <= 90 degrees, got {[lo, hi]}")
        rv = self.priors["rv"]
        if rv.a1_septal is None:
            raise ValueError("model priors.rv.a1_septal must be set (the RV's septal x-scale)")
        if not (rv.a1 > 0 and rv.a1_septal < 0 and -rv.a1_septal / rv.a1 * (1 + self.heads.ratio_range) < 1):
            raise ValueError(f"model priors.rv.a1_septal must be negative with |a1_septal| / a1 * (1 + "
                             f"heads.ratio_range) < 1 (the septal half bulges toward the free wall and never "
                             f"crosses it); got a1_septal {rv.a1_septal}, a1 {rv.a1}, ratio_range "
                             f"{self.heads.ratio_range}")
        if any(self.priors[s].a1_septal is not None for s in SURFACES if s != "rv"):
            raise ValueError("model priors: a1_septal is an RV parameter; leave it null for lv_endo and lv_epi")
        if not self.rv_septal_power >= 1:
            raise ValueError(f"model rv_septal_power must be at least 1 (the septum inside the free wall), got "
                             f"{self.rv_septal_power}")
        if self.flow.conditioning not in FLOW_CONDITIONINGS:
            raise ValueError(f"model flow.conditioning '{self.flow.conditioning}' unknown; use "
                             f"{' or '.join(FLOW_CONDITIONINGS)}")
        if any(not width > 0 for width in self.flow.data_widths):
            raise ValueError(f"model flow.data_widths must be positive kernel widths (normalised units), got "
                             f"{list(self.flow.data_widths)}")
        if self.flow.data_grid < 2:
            raise ValueError(f"model flow.data_grid must be at least 2 nodes per axis, got {self.flow.data_grid}")
        if self.flow.solver not in ("rk4", "euler", "midpoint", "dopri5", "bosh3", "adaptive_heun"):
            raise ValueError(f"model flow.solver '{self.flow.solver}' unknown; use rk4 (default) or dopri5")
        if len(self.encoder.channels) < 1:
            raise ValueError("model encoder.channels needs at least one entry")

    def u_range(self, surface: str) -> tuple[float, float]:
        """(u_min, u_max) in radians of ``surface``."""
        deg = self.grid.rv_u_range if surface == "rv" else self.grid.lv_u_range
        return (math.radians(deg[0]), math.radians(deg[1]))

    def resolution(self, surface: str) -> tuple[int, int]:
        """Default (n_u, n_v) of ``surface``; n_u is also its number of knots U."""
        g = self.grid
        return (g.rv_n_u, g.rv_n_v) if surface == "rv" else (g.lv_n_u, g.lv_n_v)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (lists, not tuples); ``NDMConfig.from_dict(cfg.to_dict()) == cfg``."""
        return _plain(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> "NDMConfig":
        """Build from a partial nested dict; unknown keys raise ``ValueError`` naming their path."""
        return _build(cls(), data or {}, "model")


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _coerce(default: Any, value: Any, path: str) -> Any:
    """``value`` converted to the type of ``default`` (tuples from lists, floats from ints)."""
    if isinstance(default, bool) or isinstance(value, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{path} must be true or false, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{path} must be a list, got {value!r}")
        if default and len(value) != len(default) and not all(isinstance(d, int) for d in default):
            raise ValueError(f"{path} must have {len(default)} entries, got {len(value)}")
        item = default[0] if default else value[0] if value else 0.0
        return tuple(_coerce(item, v, f"{path}[{i}]") for i, v in enumerate(value))
    if isinstance(default, float) and isinstance(value, (int, float)):
        return float(value)
    if isinstance(default, int) and isinstance(value, int):
        return value
    if isinstance(default, str) and isinstance(value, str):
        return value
    if default is None and (value is None or isinstance(value, (int, float))):
        return None if value is None else float(value)
    if isinstance(default, float) and value is None:
        raise ValueError(f"{path} must be a number, got null")
    raise ValueError(f"{path} must be of type {type(default).__name__}, got {value!r}")


def _build(default: Any, data: Any, path: str) -> Any:
    if dataclasses.is_dataclass(default):
        if not isinstance(data, dict):
            raise ValueError(f"{path} must be a mapping, got {data!r}")
        names = [f.name for f in dataclasses.fields(default)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(f'{path}.{u}' for u in unknown)}; known: {', '.join(names)}")
        kwargs = {n: _build(getattr(default, n), data[n], f"{path}.{n}") if n in data else getattr(default, n)
                  for n in names}
        return type(default)(**kwargs)
    if isinstance(default, dict):  # priors: surface -> SurfacePrior
        if not isinstance(data, dict):
            raise ValueError(f"{path} must be a mapping, got {data!r}")
        unknown = sorted(set(data) - set(default))
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(f'{path}.{u}' for u in unknown)}; known: {', '.join(default)}")
        return {k: _build(v, data[k], f"{path}.{k}") if k in data else v for k, v in default.items()}
    return _coerce(default, data, path)
