"""Spotlighting matched objects through the trifocal tensor, verified by the cameras (Shen et al. 2013, §IV-B–C).

**Transfer.** A left centroid ``c`` and a right centroid ``c′`` of one object are carried into the
projector by point–line–point transfer, ``c″ = (Σ_i cⁱ T_i)ᵀ l′`` with ``l′`` a line through ``c′``
(the paper's eq. 6; :func:`~diffprocam.models.transfer_point`). Centroids at an epipole have no
transfer (the set ``C̄`` of §IV-B excludes them), nor do points that land outside the projector image.

**Spotlight verification** (§IV-B). For each candidate pair, in the left camera's order of attention,
the projector shows a solid disc at ``c″`` (the paper's 30-pixel circle at 1024×768, scaled to the
projector) and both cameras look at what it lit: the difference to the image with the projector dark.
If ``c ↔ c′`` is the right pair, the ray of ``c″`` passes through the object's point and the spot
lands on the object in *both* cameras; a wrong pair puts the 3-D point off the surface, and the spot
lands elsewhere in at least one of them (a left object that the right camera does not see cannot be
lit inside a right region it is not in). The pair is accepted when the centroid of the lit spot lies
inside the candidate's region in each camera and most of the spot falls on it, and when the feedback
ellipse below lights a good part of both regions (a spot that straddles an occlusion edge can land on
two neighbouring objects, one per camera; their ellipse lights one of them only). The paper checks the
left camera only; checking both is what keeps one-camera objects out.

**Feedback** (§IV-C). A verified object gets the projector ellipse of its two outlines
(:func:`~diffprocam.fit.spotlight_ellipse`: centre, vertices and co-vertices transferred), and the cameras
measure how much of the object it lights (the ellipse feedback). Objects are presented in order of
saliency, each for a dwell time, until the user confirms one or skips (:class:`SpotlightCycle`).

An object already spotlit (a second salient region on the same object) is recognised by its transfer
landing inside an earlier object's ellipse and is not presented twice.
"""

import dataclasses
from collections.abc import Callable

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from ..fit import Ellipse, spotlight_ellipse
from ..models import fundamental_from_trifocal, transfer_point
from ._disparity import remove_background
from ._saliency import itti_koch_saliency, salient_candidates
from ._stereo_matching import DEFAULT_THRESHOLDS, Candidate, MatchingThresholds, match_candidates

# The paper's spotlight: a 30-pixel disc on a 1024-pixel-wide projector.
SPOT_DIAMETER_FRACTION = 30.0 / 1024.0

# observe(projector_image (Hp, Wp) uint8) -> (left, right) camera images, RGB (H, W, 3) or grey (H, W).
Observe = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass(frozen=True, eq=False)
class SpotlitObject:
    """An object found in both cameras and lit by the projector.

    **Fields:** ``left``, ``right``: its :class:`~diffprocam.perceive.Candidate` in each camera;
    ``projector``: the transferred centroid ``c″`` ``(2,)`` (projector pixels); ``ellipse``: the
    feedback :class:`~diffprocam.fit.Ellipse` in the projector (``None`` where the outlines do not give
    one); ``verified``: whether the spotlight was seen on it in both cameras (``False`` when matched by
    geometry alone, without a projector to check with); ``coverage``: the fraction of the object's region
    lit by the ellipse in the left and right camera (``None`` without verification).
    """

    left: Candidate
    right: Candidate
    projector: np.ndarray
    ellipse: Ellipse | None
    verified: bool
    coverage: tuple[float, float] | None = None

    @property
    def saliency(self) -> float:
        return self.left.saliency


def spot_pattern(projector_size: tuple[int, int], centre, radius: float) -> np.ndarray:
    """A projector image ``(Hp, Wp)`` uint8: black with a white disc of ``radius`` px at ``centre``."""
    width, height = projector_size
    image = np.zeros((height, width), np.uint8)
    shift = 4  # cv2 draws at 1/16-pixel precision
    centre_fixed = tuple(int(round(float(x) * (1 << shift))) for x in centre)
    cv2.circle(image, centre_fixed, int(round(radius * (1 << shift))), 255, -1, cv2.LINE_8, shift)
    return image


def ellipse_pattern(projector_size: tuple[int, int], ellipse: Ellipse, n: int = 64) -> np.ndarray:
    """A projector image ``(Hp, Wp)`` uint8: the filled ellipse in white on black."""
    width, height = projector_size
    image = np.zeros((height, width), np.uint8)
    polygon = np.round(np.asarray(ellipse.polygon(n)) * 16).astype(np.int32)
    cv2.fillPoly(image, [polygon], 255, cv2.LINE_8, 4)
    return image


def _grey(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image, np.float32)
    return image.mean(axis=-1) if image.ndim == 3 else image


@dataclasses.dataclass(frozen=True)
class SpotCheck:
    """What a camera saw of a projected spot: ``lit_px`` (pixels brighter by the threshold),
    ``on_region_px`` (of them, on the candidate's region), ``centroid`` of the lit pixels (NaN if none)."""

    lit_px: int
    on_region_px: int
    centroid: np.ndarray

    def lands_on(self, region: np.ndarray, min_fraction: float = 0.6, min_px: int = 6) -> bool:
        """Whether the spot's centroid is on ``region`` (dilated by 2 px) with at least ``min_fraction``
        of the lit pixels and ``min_px`` pixels on it."""
        if self.lit_px == 0 or not np.all(np.isfinite(self.centroid)):
            return False
        grown = cv2.dilate(region.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
        u, v = np.round(self.centroid).astype(int)
        inside = 0 <= v < region.shape[0] and 0 <= u < region.shape[1] and bool(grown[v, u])
        return inside and self.on_region_px >= max(min_px, min_fraction * self.lit_px)


def check_spot(
    before: np.ndarray, after: np.ndarray, region: np.ndarray, threshold: float = 25.0
) -> SpotCheck:
    """Compare a camera's images without and with a spot (grey levels) on a candidate's ``region``."""
    lit = (_grey(after) - _grey(before)) > threshold
    lit = cv2.morphologyEx(lit.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)) > 0
    v, u = np.nonzero(lit)
    centroid = np.array([u.mean(), v.mean()]) if u.size else np.full(2, np.nan)
    return SpotCheck(int(u.size), int(np.count_nonzero(lit & region)), centroid)


def region_coverage(
    before: np.ndarray, after: np.ndarray, region: np.ndarray, threshold: float = 25.0
) -> float:
    """The fraction of ``region`` that a projected pattern lit (the ellipse feedback)."""
    lit = (_grey(after) - _grey(before)) > threshold
    area = int(np.count_nonzero(region))
    return float(np.count_nonzero(lit & region) / area) if area else 0.0


def _inside_ellipse(ellipse: Ellipse, point: np.ndarray) -> bool:
    c, (a, b), angle = np.asarray(ellipse.centre), np.asarray(ellipse.semi_axes), float(ellipse.angle)
    d = np.asarray(point, float) - c
    x, y = d[0] * np.cos(angle) + d[1] * np.sin(angle), -d[0] * np.sin(angle) + d[1] * np.cos(angle)
    return (x / max(a, 1e-9)) ** 2 + (y / max(b, 1e-9)) ** 2 <= 1.0


_transfer_jit = jax.jit(transfer_point)
_fundamental_jit = jax.jit(fundamental_from_trifocal)


def _transfer(T: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~diffprocam.models.transfer_point` of ``n`` pairs, compiled once per power-of-two batch
    (the pairs are padded with copies of the first)."""
    n = len(x1)
    size = 1 << max(n - 1, 1).bit_length()
    pad = np.repeat(x1[:1], size - n, axis=0), np.repeat(x2[:1], size - n, axis=0)
    x3, valid = _transfer_jit(
        jnp.asarray(T), jnp.asarray(np.concatenate([x1, pad[0]])), jnp.asarray(np.concatenate([x2, pad[1]]))
    )
    return np.asarray(x3)[:n], np.asarray(valid)[:n]


def spotlight_candidates(
    left: list[Candidate],
    right: list[Candidate],
    T: np.ndarray,
    projector_size: tuple[int, int],
    observe: Observe | None = None,
    thresholds: MatchingThresholds = DEFAULT_THRESHOLDS,
    spot_radius: float | None = None,
    margin_px: float = 2.0,
    min_coverage: float = 0.3,
) -> list[SpotlitObject]:
    """Match the candidates of the two cameras and spotlight each matched object (module docstring).

    **Arguments:**

    - ``left``, ``right``: candidates in each camera's order of attention
      (:func:`~diffprocam.perceive.salient_candidates`).
    - ``T``: the trifocal tensor of (left, right, projector), pixels, ``T[i, j, k] = T_i^{jk}``.
    - ``projector_size``: ``(width, height)``; ``None`` (only without ``observe``) keeps transfers that
      land anywhere.
    - ``observe``: shows a projector image and returns both cameras' images under it; ``None`` matches by
      the pre-filter and the epipolar constraint alone, unverified: pairs that are each other's best
      candidate both ways.
    - ``thresholds``: the pre-filter's; ``spot_radius``: the verification disc's radius in projector
      pixels (default: the paper's 30 px at 1024 wide, scaled, at least 4 px); ``margin_px``: how far
      inside the projector image ``c″`` must land; ``min_coverage``: the smallest fraction of the region
      that the feedback ellipse must light in each camera for the match to stand.

    **Returns:** :class:`SpotlitObject` s, most salient first, each object once.
    """
    T = np.asarray(T, np.float64)
    if projector_size is None and observe is not None:
        raise ValueError("projector_size: needed to draw the spotlights that observe shows")
    width, height = projector_size if projector_size is not None else (np.inf, np.inf)
    radius = max(4.0, 0.5 * SPOT_DIAMETER_FRACTION * width) if spot_radius is None else float(spot_radius)
    F21 = np.asarray(_fundamental_jit(jnp.asarray(T))[0])
    options = match_candidates(left, right, F21, thresholds)
    if observe is None:  # no spot to check with: keep mutual best matches only
        reverse = match_candidates(right, left, F21.T, thresholds)
        options = [[j for j in js if reverse[j][:1] == [i]] for i, js in enumerate(options)]
    pairs = [(i, j) for i, js in enumerate(options) for j in js]
    if not pairs:
        return []
    x3, valid = _transfer(
        T, np.array([left[i].centroid for i, _ in pairs]), np.array([right[j].centroid for _, j in pairs])
    )
    transfers = {pair: x3[k] for k, pair in enumerate(pairs) if valid[k]}
    dark = observe(np.zeros((int(height), int(width)), np.uint8)) if observe is not None else None
    used: set[int] = set()
    found: list[SpotlitObject] = []
    for i, js in enumerate(options):
        for j in js:
            c3 = transfers.get((i, j))
            if j in used or c3 is None:
                continue
            if not (
                margin_px <= c3[0] <= width - 1 - margin_px and margin_px <= c3[1] <= height - 1 - margin_px
            ):
                continue
            if any(o.ellipse is not None and _inside_ellipse(o.ellipse, c3) for o in found):
                used.add(j)  # a second region of an object already spotlit
                break
            if observe is not None:
                lit = observe(spot_pattern(projector_size, c3, radius))
                checks = [
                    check_spot(b, a, c.mask) for b, a, c in zip(dark, lit, (left[i], right[j]), strict=True)
                ]
                if not all(
                    check.lands_on(c.mask) for check, c in zip(checks, (left[i], right[j]), strict=True)
                ):
                    continue
            try:
                ellipse = spotlight_ellipse(T, left[i].contour, right[j].contour)
            except ValueError:
                ellipse = None
            coverage = None
            if observe is not None and ellipse is not None:
                lit = observe(ellipse_pattern(projector_size, ellipse))
                coverage = tuple(
                    region_coverage(b, a, c.mask)
                    for b, a, c in zip(dark, lit, (left[i], right[j]), strict=True)
                )
                if min(coverage) < min_coverage:  # the ellipse lights one view's region, not the other's
                    continue
            found.append(SpotlitObject(left[i], right[j], c3, ellipse, observe is not None, coverage))
            used.add(j)
            break
    return found


class SpotlightCycle:
    """Present objects one after another, each for ``dwell_s`` seconds, until the user confirms one.

    A pure state machine (the runtime feeds it the clock and the user's input — a key, a touch on the
    projected interface, a ROS message): :meth:`update` returns the index of the object to light now, and
    :attr:`confirmed` becomes that index on ``"confirm"``. ``"skip"`` moves to the next object at once;
    after the last object the cycle starts again from the most salient. :attr:`presented` counts the
    presentations begun so far (the first :meth:`update` begins the first; one object alone is presented
    again when its dwell ends).
    """

    COMMANDS = ("confirm", "skip")

    def __init__(self, n_objects: int, dwell_s: float = 5.0):
        if n_objects < 0:
            raise ValueError(f"n_objects: expected a count, got {n_objects}")
        if not dwell_s > 0:
            raise ValueError(f"dwell_s: expected a positive dwell time in seconds, got {dwell_s}")
        self.n_objects, self.dwell_s = n_objects, float(dwell_s)
        self.current: int | None = 0 if n_objects else None
        self.confirmed: int | None = None
        self.presented = 0
        self._since: float | None = None

    def update(self, now: float, command: str | None = None) -> int | None:
        """Advance to time ``now`` (seconds) with the user's ``command`` (``None``, ``"confirm"`` or
        ``"skip"``); returns the object to light (``None``: nothing to show)."""
        if command is not None and command not in self.COMMANDS:
            raise ValueError(f"command: expected one of {self.COMMANDS}, got {command!r}")
        if self.current is None or self.confirmed is not None:
            return self.confirmed
        if self._since is None:
            self._since, self.presented = now, 1
        if command == "confirm":
            self.confirmed = self.current
            return self.confirmed
        if command == "skip" or now - self._since >= self.dwell_s:
            self.current = (self.current + 1) % self.n_objects
            self._since, self.presented = now, self.presented + 1
        return self.current


def spotlight_salient_objects(
    left_rgb: np.ndarray,
    right_rgb: np.ndarray,
    T: np.ndarray,
    projector_size: tuple[int, int],
    disparity: tuple | None = None,
    observe: Observe | None = None,
    segmenter=None,
    thresholds: MatchingThresholds = DEFAULT_THRESHOLDS,
) -> list[SpotlitObject]:
    """The whole of §IV-A–C on one stereo pair: saliency (with the disparity channel when given), candidates
    in each camera, matching and spotlighting.

    **Arguments:** ``left_rgb``, ``right_rgb``: ``(H, W, 3)`` RGB images under room light, the same size;
    ``T``, ``projector_size``, ``observe``, ``thresholds``: as :func:`spotlight_candidates`;
    ``disparity``: ``(left, right)`` :class:`~diffprocam.perceive.StripeDisparity` s
    (:func:`~diffprocam.perceive.stripe_disparity`) or ``None``; ``segmenter``: as
    :func:`~diffprocam.perceive.salient_candidates`.

    **Returns:** :class:`SpotlitObject` s, most salient first; empty when nothing stands out (a uniform
    image has zero saliency). **Raises:** ``ValueError`` for images that are not RGB or not the same size.
    """
    left_rgb, right_rgb = np.asarray(left_rgb), np.asarray(right_rgb)
    for name, image in (("left", left_rgb), ("right", right_rgb)):
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"{name} image: expected an (H, W, 3) RGB image, got shape {image.shape}")
    if left_rgb.shape != right_rgb.shape:
        raise ValueError(
            f"images of different sizes: left {left_rgb.shape[1]}x{left_rgb.shape[0]}, right "
            f"{right_rgb.shape[1]}x{right_rgb.shape[0]}; the two cameras' images must have the same size"
        )
    candidates = []
    for k, image in enumerate((left_rgb, right_rgb)):
        raw = None if disparity is None else disparity[k].disparity
        foreground = None if raw is None else remove_background(raw)
        maps = itti_koch_saliency(image, foreground)
        candidates.append(salient_candidates(image, maps.saliency, raw, segmenter))
    return spotlight_candidates(candidates[0], candidates[1], T, projector_size, observe, thresholds)
