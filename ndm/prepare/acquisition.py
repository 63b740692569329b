"""Acquisition simulator: which planes a cardiac MR exam images of a subject-phase, and how they are misplaced.

An :class:`AcquisitionProtocol` holds the settings; :func:`draw_acquisition` turns it, the heart axes and a
seed into one :class:`Acquisition` (a draw): the SAX stack (count, spacing, depth of every slice below the
basal plane, the slice left out), the LAX views and their angles, one in-plane breath-hold shift per slice,
the in-plane pixel size and the per-point contour noise. Applying a draw to a label map or to meshes is
:mod:`ndm.prepare.slicing` (``slice_subject(..., protocol=...)``, ``slice_meshes``). Every number, its source
and the modelling choices: ``docs/acquisition.md``.

Protocols:

- ``paper``: the paper's sampling, today's default: :data:`PAPER_SAX_COUNT` SAX planes evenly spaced between
  :data:`SAX_MARGIN` x L below the base centre and :data:`SAX_MARGIN` x L above the apex (L = apex-base
  length), the three LAX planes of :data:`LAX_ANGLES_DEG`, no shift, no slice left out, the mask's own pixel
  size (``pixel_mm`` None) and no noise. The draw does not depend on the seed.
- ``clinical``: a routine CMR exam. SAX spacing uniform in :data:`CLINICAL_SAX_SPACING_MM`; the operator plans
  the stack from the base: the first slice :data:`BASAL_OFFSET_MM` (uniform) below the basal plane, at the
  mitral level, and slice ``k`` at ``offset + k * spacing``; the count is uniform in
  :data:`CLINICAL_SAX_COUNT` but at most the number of slices that fit down to :data:`APEX_CLEARANCE_MM`
  above the apex (the stack reaches the apex whenever the drawn count is at least that number); with
  probability :data:`DROP_PROBABILITY` the basal or the apical slice (even odds) is missing; 0-4 LAX views
  (count uniform, views a uniform subset of :data:`LAX_VIEWS`); breath-hold shifts: a per-stack mean shift
  magnitude ``M ~ Gamma`` with mean :data:`MEAN_SHIFT_MM` and SD :data:`MEAN_SHIFT_SD_MM`, then every slice
  (SAX and LAX: each is its own breath-hold) shifted in-plane by an isotropic 2-D Gaussian of per-axis SD
  ``M / sqrt(pi / 2)`` (so ``E|shift| = M``); pixel size uniform in :data:`CLINICAL_PIXEL_MM`; per-point
  in-plane Gaussian noise of SD :data:`CLINICAL_NOISE_PX` pixels; the SAX stack planned off the LV's own long
  axis: its common normal is the long axis tilted by an isotropic 2-D Gaussian angle of per-axis SD
  :data:`CLINICAL_SAX_TILT_SD_DEG` (towards the RV direction and towards ``long_axis x rv``; mean tilt
  :data:`CLINICAL_SAX_TILT_SD_DEG` x sqrt(pi / 2), about 10 degrees, as measured on the shipped real stacks:
  docs/acquisition.md). The LAX views stay planned on the LV's own long axis.

Every random variate of the clinical protocol is drawn on every call, in a fixed order and with fixed sizes,
so an override of one factor leaves the draws of the others unchanged.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ndm.checks import reject_unknown_keys
from ndm.prepare.heart_axes import HeartAxes

PROTOCOLS: tuple[str, ...] = ("paper", "clinical")
#: LAX views a clinical exam draws from, in the order their planes are listed.
LAX_VIEWS: tuple[str, ...] = ("lax4ch", "lax2ch", "lax3ch", "rvot")
#: The paper's LAX planes: angle (degrees) about the long axis from the LV -> RV direction.
LAX_ANGLES_DEG: dict[str, float] = {"lax4ch": 0.0, "lax2ch": 60.0, "lax3ch": 120.0}
#: Tilt (degrees) of the RVOT plane's in-plane long direction away from the LV long axis (see docs/acquisition.md).
RVOT_TILT_DEG = 30.0
#: The angle recorded for each LAX view: its rotation about the long axis, or for ``rvot`` its tilt.
VIEW_ANGLES_DEG: dict[str, float] = {**LAX_ANGLES_DEG, "rvot": RVOT_TILT_DEG}
DROP_CHOICES: tuple[str, ...] = ("none", "basal", "apical")

#: Paper protocol: SAX planes, and the fraction of the apex-base length left free at each end of the stack.
PAPER_SAX_COUNT = 10
SAX_MARGIN = 0.08
#: Largest SAX count a protocol may ask for (also the number of SAX shift slots drawn).
MAX_SAX_SLICES = 30

CLINICAL_SAX_COUNT: tuple[int, int] = (6, 14)
CLINICAL_SAX_SPACING_MM: tuple[float, float] = (8.0, 10.0)
#: Depth (mm) of the first (basal) slice below the basal plane: at the mitral level, clear of the mask's
#: smoothed basal cut (2 x the 1 mm smoothing), within half a slice gap.
BASAL_OFFSET_MM: tuple[float, float] = (2.0, 5.0)
#: The deepest SAX slice stays this far (mm) above the apex, so it still cuts the apical myocardium.
APEX_CLEARANCE_MM = 4.0
DROP_PROBABILITY = 0.14
MEAN_SHIFT_MM = 1.82
MEAN_SHIFT_SD_MM = 1.60
CLINICAL_PIXEL_MM: tuple[float, float] = (1.5, 2.1)
CLINICAL_NOISE_PX = 0.5
#: Per-axis SD (degrees) of the tilt of a clinical SAX stack's normal away from the LV long axis.
CLINICAL_SAX_TILT_SD_DEG = 8.0


def sax_name(index: int) -> str:
    """Name of the ``index``-th SAX slice of a stack (0 = most basal): ``sax00``, ``sax01``, ..."""
    return f"sax{index:02d}"


def acquisition_seed(seed: int, subject: str, phase: str, epoch: int = 0) -> int:
    """Seed in ``[0, 2**63)`` of one subject-phase's draw, from the run seed (and the training epoch).

    SHA-256 of the JSON list ``[seed, subject, phase, epoch]``: the same in every Python process and on every
    platform (Python's ``hash`` of a string is salted per process).
    """
    text = json.dumps([int(seed), str(subject), str(phase), int(epoch)])
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little") >> 1


def _optional_number(value: float | None, what: str, positive: bool) -> None:
    """Raise ``ValueError`` unless ``value`` is None or a finite number ``> 0`` (``positive``) or ``>= 0``."""
    if value is None:
        return
    if not np.isfinite(value) or value < 0 or (positive and value == 0):
        raise ValueError(f"acquisition.{what} must be a finite number {'> 0' if positive else '>= 0'}, got {value}")


@dataclass(frozen=True)
class AcquisitionProtocol:
    """Settings of the acquisition simulator (``None``: the protocol's own value; see the module docstring).

    Attributes:
        name: ``paper`` (the paper's fixed planes, no misplacement) or ``clinical`` (a routine exam, drawn).
        sax_count: SAX slices before any is left out (2-:data:`MAX_SAX_SLICES`). Paper: evenly spread over
            the LV as the paper does; clinical: the stack from the base at the drawn spacing, at most what fits.
        shift_sd_mm: per-axis SD (mm) of every slice's in-plane shift, fixed instead of drawn per stack
            (mean shift magnitude = ``shift_sd_mm * sqrt(pi / 2)``); 0 turns shifts off.
        drop_slice: ``none``, ``basal`` or ``apical``: the SAX slice left out, instead of drawn.
        lax_views: the LAX views imaged, names from :data:`LAX_VIEWS` (any number, 0 included).
        noise_px: SD of the per-point in-plane contour noise, in pixels (needs a pixel size: the paper
            protocol keeps the mask's own pixels, so set ``pixel_mm`` with it).
        pixel_mm: in-plane pixel size (mm) the contours are drawn at, instead of drawn.
        sax_tilt_sd_deg: per-axis SD (degrees) of the SAX stack's tilt off the LV long axis, fixed instead of
            :data:`CLINICAL_SAX_TILT_SD_DEG`; 0 turns the tilt off (the paper protocol has none).
    """

    name: str = "paper"
    sax_count: int | None = None
    shift_sd_mm: float | None = None
    drop_slice: str | None = None
    lax_views: tuple[str, ...] | None = None
    noise_px: float | None = None
    pixel_mm: float | None = None
    sax_tilt_sd_deg: float | None = None

    def __post_init__(self) -> None:
        if self.name not in PROTOCOLS:
            raise ValueError(f"acquisition.name '{self.name}' is unknown; use one of {', '.join(PROTOCOLS)}")
        if self.sax_count is not None and not 2 <= int(self.sax_count) <= MAX_SAX_SLICES:
            raise ValueError(f"acquisition.sax_count must be 2-{MAX_SAX_SLICES}, got {self.sax_count}")
        if self.drop_slice is not None and self.drop_slice not in DROP_CHOICES:
            raise ValueError(f"acquisition.drop_slice '{self.drop_slice}' is unknown; use {', '.join(DROP_CHOICES)}")
        if self.lax_views is not None:
            views = tuple(self.lax_views)
            unknown = sorted(set(views) - set(LAX_VIEWS))
            if unknown or len(set(views)) != len(views):
                raise ValueError(f"acquisition.lax_views {list(views)}: give distinct names of {', '.join(LAX_VIEWS)}")
            object.__setattr__(self, "lax_views", views)
        _optional_number(self.shift_sd_mm, "shift_sd_mm", positive=False)
        _optional_number(self.noise_px, "noise_px", positive=False)
        _optional_number(self.pixel_mm, "pixel_mm", positive=True)
        _optional_number(self.sax_tilt_sd_deg, "sax_tilt_sd_deg", positive=False)
        if self.name == "paper" and (self.noise_px or 0.0) > 0 and self.pixel_mm is None:
            raise ValueError("acquisition.noise_px is in pixels, and the paper protocol keeps the mask's own "
                             "pixels: set acquisition.pixel_mm too")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "acquisition") -> "AcquisitionProtocol":
        """Build from a config mapping; unknown keys raise ``ValueError`` naming ``where.key``."""
        reject_unknown_keys(data, [f.name for f in fields(cls)], where)
        return cls(**{key: tuple(value) if key == "lax_views" and value is not None else value
                      for key, value in data.items()})

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["lax_views"] = None if self.lax_views is None else list(self.lax_views)
        return out


@dataclass(frozen=True)
class Acquisition:
    """One draw of a protocol for one subject-phase (all lengths mm, in-plane vectors along the plane's
    ``axis_u``, ``axis_v``).

    Attributes:
        protocol: the settings it was drawn from.
        seed: the seed it was drawn with (also seeds the per-point noise).
        sax_depths_mm: depth below the base centre along the stack's normal (the long axis when untilted) of
            every planned SAX slice, ``sax00`` (most basal) first; dropped slices included.
        sax_spacing_mm: distance between neighbouring planned SAX slices.
        dropped: names of the planned SAX slices that were not acquired.
        lax_views: LAX view name -> angle (degrees): the rotation about the long axis from the LV -> RV
            direction, or for ``rvot`` its tilt (:data:`RVOT_TILT_DEG`).
        shift_sd_mm: per-axis SD of the in-plane shifts of this stack (0: no shifts).
        shifts_mm: acquired plane name -> its in-plane shift ``(u, v)``.
        pixel_mm: in-plane pixel size; ``None`` = the mask's own (the paper protocol).
        noise_sd_mm: per-axis SD of the in-plane Gaussian noise added to every contour point.
        sax_tilt_deg: the SAX stack's tilt (degrees) off the LV long axis, ``(towards rv, towards long_axis x
            rv)``: the stack's normal is the long axis rotated by ``|tilt|`` about the in-plane axis
            orthogonal to ``tilt`` (:func:`ndm.prepare.slicing.tilted_sax_axes`); ``(0, 0)``: the LV's own long axis.
    """

    protocol: AcquisitionProtocol
    seed: int
    sax_depths_mm: tuple[float, ...]
    sax_spacing_mm: float
    dropped: tuple[str, ...]
    lax_views: dict[str, float]
    shift_sd_mm: float
    shifts_mm: dict[str, tuple[float, float]]
    pixel_mm: float | None
    noise_sd_mm: float
    sax_tilt_deg: tuple[float, float] = (0.0, 0.0)

    @property
    def sax_names(self) -> list[str]:
        """Names of every planned SAX slice, basal first (dropped ones included)."""
        return [sax_name(k) for k in range(len(self.sax_depths_mm))]

    @property
    def sax_count(self) -> int:
        """SAX slices acquired (planned minus dropped)."""
        return len(self.sax_depths_mm) - len(self.dropped)

    @property
    def plane_names(self) -> list[str]:
        """Names of the acquired planes in order: the SAX slices kept, then the LAX views."""
        return [name for name in self.sax_names if name not in self.dropped] + list(self.lax_views)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; ``sax_count`` is added for the reader (it is derived)."""
        return {"protocol": self.protocol.to_dict(), "seed": int(self.seed), "sax_count": self.sax_count,
                "sax_spacing_mm": float(self.sax_spacing_mm), "sax_depths_mm": [float(d) for d in self.sax_depths_mm],
                "dropped": list(self.dropped), "lax_views": {k: float(v) for k, v in self.lax_views.items()},
                "shift_sd_mm": float(self.shift_sd_mm),
                "shifts_mm": {k: [float(v[0]), float(v[1])] for k, v in self.shifts_mm.items()},
                "pixel_mm": None if self.pixel_mm is None else float(self.pixel_mm),
                "noise_sd_mm": float(self.noise_sd_mm),
                "sax_tilt_deg": [float(t) for t in self.sax_tilt_deg]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Acquisition":
        """Inverse of :meth:`to_dict` (a draw written before ``sax_tilt_deg`` existed reads as untilted);
        raises ``ValueError`` on unknown keys or a ``sax_count`` that disagrees."""
        names = [f.name for f in fields(cls)]
        reject_unknown_keys(data, [*names, "sax_count"], "acquisition")
        out = cls(protocol=AcquisitionProtocol.from_dict(data["protocol"], "acquisition.protocol"),
                  seed=int(data["seed"]), sax_depths_mm=tuple(float(d) for d in data["sax_depths_mm"]),
                  sax_spacing_mm=float(data["sax_spacing_mm"]), dropped=tuple(data["dropped"]),
                  lax_views={str(k): float(v) for k, v in data["lax_views"].items()},
                  shift_sd_mm=float(data["shift_sd_mm"]),
                  shifts_mm={str(k): (float(v[0]), float(v[1])) for k, v in data["shifts_mm"].items()},
                  pixel_mm=None if data["pixel_mm"] is None else float(data["pixel_mm"]),
                  noise_sd_mm=float(data["noise_sd_mm"]),
                  sax_tilt_deg=tuple(float(t) for t in data.get("sax_tilt_deg", (0.0, 0.0))))
        if "sax_count" in data and int(data["sax_count"]) != out.sax_count:
            raise ValueError(f"acquisition.sax_count {data['sax_count']} disagrees with its slices ({out.sax_count})")
        return out


@dataclass(frozen=True)
class _Variates:
    """Every random variate of the clinical protocol, drawn in one fixed order (see :func:`_draw_variates`)."""

    spacing_mm: float
    basal_offset_mm: float
    sax_count: int
    drop_slice: str
    lax_views: tuple[str, ...]
    mean_shift_mm: float
    unit_shifts: np.ndarray  # (MAX_SAX_SLICES + len(LAX_VIEWS), 2) standard normal; SAX slots first
    pixel_mm: float
    unit_tilt: np.ndarray  # (2,) standard normal: the SAX stack's tilt towards rv and long_axis x rv


def _draw_variates(seed: int) -> _Variates:
    """The clinical draws of ``numpy.random.default_rng(seed)``, always all of them, always in this order."""
    rng = np.random.default_rng(seed)
    spacing = float(rng.uniform(*CLINICAL_SAX_SPACING_MM))
    offset = float(rng.uniform(*BASAL_OFFSET_MM))
    count = int(rng.integers(CLINICAL_SAX_COUNT[0], CLINICAL_SAX_COUNT[1] + 1))
    dropped, basal = rng.random() < DROP_PROBABILITY, rng.random() < 0.5
    n_lax = int(rng.integers(0, len(LAX_VIEWS) + 1))
    views = tuple(LAX_VIEWS[i] for i in np.sort(rng.permutation(len(LAX_VIEWS))[:n_lax]))
    shape = (MEAN_SHIFT_MM / MEAN_SHIFT_SD_MM) ** 2
    mean_shift = float(rng.gamma(shape, MEAN_SHIFT_MM / shape))
    unit = rng.standard_normal((MAX_SAX_SLICES + len(LAX_VIEWS), 2))
    pixel = float(rng.uniform(*CLINICAL_PIXEL_MM))
    tilt = rng.standard_normal(2)
    return _Variates(spacing, offset, count, ("basal" if basal else "apical") if dropped else "none", views,
                     mean_shift, unit, pixel, tilt)


def _sax_stack(protocol: AcquisitionProtocol, draws: _Variates, length_mm: float) -> tuple[np.ndarray, float]:
    """``(N,)`` depths (mm below the base centre) of the planned SAX slices and their spacing (mm)."""
    if protocol.name == "paper":
        n = protocol.sax_count or PAPER_SAX_COUNT
        depths = np.linspace(SAX_MARGIN, 1.0 - SAX_MARGIN, n) * length_mm
        return depths, float((depths[-1] - depths[0]) / (n - 1))
    fit = int(np.floor((length_mm - APEX_CLEARANCE_MM - draws.basal_offset_mm) / draws.spacing_mm)) + 1
    n = max(1, min(protocol.sax_count or draws.sax_count, fit))
    return draws.basal_offset_mm + draws.spacing_mm * np.arange(n), draws.spacing_mm


def _resolved(protocol: AcquisitionProtocol, key: str, clinical: Any, paper: Any) -> Any:
    """A factor's value: the protocol's override, else the clinical draw or the paper value."""
    override = getattr(protocol, key)
    if override is not None:
        return override
    return clinical if protocol.name == "clinical" else paper


def _dropped(choice: str, n_planned: int) -> tuple[str, ...]:
    """The SAX slice names left out of a stack of ``n_planned`` (none from a stack of fewer than 2)."""
    if choice == "none" or n_planned < 2:
        return ()
    return (sax_name(0),) if choice == "basal" else (sax_name(n_planned - 1),)


def draw_acquisition(protocol: AcquisitionProtocol, axes: HeartAxes, seed: int) -> Acquisition:
    """One acquisition of a subject-phase whose heart axes are ``axes`` (mm), drawn with ``seed``.

    Pass ``seed = acquisition_seed(run seed, subject, phase[, epoch])`` so each subject-phase (and training
    epoch) gets its own draw. The rules are those of the module docstring; the paper protocol without
    overrides gives the same acquisition for every seed.
    """
    draws = _draw_variates(seed)
    depths, spacing = _sax_stack(protocol, draws, axes.length_mm)
    dropped = _dropped(_resolved(protocol, "drop_slice", draws.drop_slice, "none"), len(depths))
    views = _resolved(protocol, "lax_views", draws.lax_views, tuple(LAX_ANGLES_DEG))
    shift_sd = float(_resolved(protocol, "shift_sd_mm", draws.mean_shift_mm / np.sqrt(np.pi / 2.0), 0.0))
    slots = {**{sax_name(k): k for k in range(len(depths))},
             **{view: MAX_SAX_SLICES + i for i, view in enumerate(LAX_VIEWS)}}
    kept = [name for name in (sax_name(k) for k in range(len(depths))) if name not in dropped] + list(views)
    # + 0.0: a zero SD records 0.0, never -0.0
    shifts = {name: tuple(float(x) for x in shift_sd * draws.unit_shifts[slots[name]] + 0.0) for name in kept}
    pixel = _resolved(protocol, "pixel_mm", draws.pixel_mm, None)
    noise_px = float(_resolved(protocol, "noise_px", CLINICAL_NOISE_PX, 0.0))
    tilt_sd = float(_resolved(protocol, "sax_tilt_sd_deg", CLINICAL_SAX_TILT_SD_DEG, 0.0))
    tilt = tuple(float(t) for t in tilt_sd * draws.unit_tilt + 0.0)
    return Acquisition(protocol=protocol, seed=int(seed), sax_depths_mm=tuple(float(d) for d in depths),
                       sax_spacing_mm=spacing, dropped=dropped,
                       lax_views={view: VIEW_ANGLES_DEG[view] for view in views}, shift_sd_mm=shift_sd,
                       shifts_mm=shifts, pixel_mm=None if pixel is None else float(pixel),
                       noise_sd_mm=noise_px * pixel if noise_px > 0 else 0.0, sax_tilt_deg=tilt)
