"""Gray decoding: bit depths, subsets of images, shadow and confidence, robust decoding under strong
indirect light (Moreno & Taubin), the map-quality measures and ``diffprocam decode``."""

import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffprocam.cli import main
from diffprocam.io import save
from diffprocam.structured_light import (
    CaptureManifest,
    PatternManifest,
    decode_gray,
    decode_quality,
    gray_code_patterns,
    separate_direct_global,
)

CAMERA = (320, 240)
PROJECTOR = (256, 192)


def _subset(manifest, keep):
    return PatternManifest(manifest.kind, manifest.projector_width, manifest.projector_height,
                           [manifest.images[i] for i in keep])  # fmt: skip


def _plane_view():
    """A tilted plane: the true projector position ``(pu, pv)`` of each camera pixel, where the
    projector reaches, and the nearest projector pixel."""
    v, u = np.mgrid[0 : CAMERA[1], 0 : CAMERA[0]].astype(np.float64)
    w = 1.0 + 2e-4 * u - 1e-4 * v
    pu, pv = (0.75 * u + 0.03 * v + 12.0) / w, (-0.02 * u + 0.75 * v + 10.0) / w
    inside = (pu >= 0) & (pu < PROJECTOR[0] - 0.5) & (pv >= 0) & (pv < PROJECTOR[1] - 0.5)
    iu = np.clip(np.round(pu), 0, PROJECTOR[0] - 1).astype(int)
    iv = np.clip(np.round(pv), 0, PROJECTOR[1] - 1).astype(int)
    return pu, pv, inside, iu, iv


def _corner_capture(alpha_max=3.0, sigma=6.0, ambient=30.0, gain=60.0, albedo=0.8, seed=0):
    """A concave corner seen head-on: each pixel receives, besides its direct light, the light of the
    mirrored pixel on the facing wall, blurred (σ px) and weighted by ``alpha`` that peaks at the crease
    (``alpha_max``) and fades to 0 80 px away; constant ambient light; 1 grey level of noise, uint8.
    Global light there is anti-correlated with the pixel's own pattern bit, the case that flips bits."""
    patterns, manifest = gray_code_patterns(*PROJECTOR)
    pu, pv, inside, iu, iv = _plane_view()
    u = np.arange(CAMERA[0])[None, :]
    alpha = alpha_max * np.clip(1 - np.abs(u - CAMERA[0] / 2) / 80, 0, 1) * np.ones((CAMERA[1], 1))
    rng = np.random.default_rng(seed)
    images = []
    for pattern in patterns:
        direct = albedo * np.where(inside, pattern[iv, iu] / 255.0, 0.0)
        indirect = alpha * cv2.GaussianBlur(direct, (0, 0), sigma)[:, ::-1]
        images.append(ambient + gain * (direct + indirect) + rng.normal(0, 1.0, direct.shape))
    images = np.clip(np.round(images), 0, 255).astype(np.uint8)
    white_indirect = alpha * cv2.GaussianBlur(albedo * inside.astype(float), (0, 0), sigma)[:, ::-1]
    return images, manifest, pu, pv, inside, alpha, gain * albedo, gain * white_indirect


def _scores(decoded, pu, pv, inside):
    """(share of lit pixels decoded within 1 px of the truth, share of decoded pixels that are not)."""
    valid = np.asarray(decoded.valid)
    right = valid & (np.abs(np.asarray(decoded.u) - pu) <= 1) & (np.abs(np.asarray(decoded.v) - pv) <= 1)
    return right[inside].mean(), (valid & ~right).sum() / max(valid.sum(), 1), right


def test_robust_decoding_survives_interreflections():
    images, manifest, pu, pv, inside, alpha, true_direct, true_global = _corner_capture()
    positives = [i for i, e in enumerate(manifest.images) if not e.inverted]
    direct_dominates = inside & (alpha < 0.9)
    for name, stack, m in (("pairs", images, manifest), ("positives", images[positives], _subset(manifest, positives))):  # fmt: skip
        plain = decode_gray(stack, m)
        robust = decode_gray(stack, m, robust=True)
        plain_right, plain_wrong, _ = _scores(plain, pu, pv, inside)
        robust_right, robust_wrong, right = _scores(robust, pu, pv, inside)
        print(f"\n{name}: plain decode {100 * plain_right:.1f}% of lit pixels right, {100 * plain_wrong:.1f}% of "
              f"decoded wrong; robust {100 * robust_right:.1f}% right, {100 * robust_wrong:.2f}% wrong; "
              f"robust right where direct light dominates: {100 * right[direct_dominates].mean():.1f}%")  # fmt: skip
        # Plain decoding turns a quarter of its pixels into wrong codes; the robust rule marks those
        # bits uncertain, keeps (nearly) every pixel the plain one got right and adds almost no errors.
        assert plain_wrong > 0.15
        assert robust_wrong < 0.01
        assert robust_right > 0.60 and robust_right > plain_right - 0.03
        assert right[direct_dominates].mean() > 0.95
    # Nayar's separation (black subtracted: ambient gone) against the scene's direct and global light,
    # on pixels whose global light is smooth across the finest stripes (away from the projection's edge).
    interior = cv2.erode(inside.astype(np.uint8), np.ones((41, 41), np.uint8)).astype(bool)
    d, g = np.asarray(robust.direct_light)[interior], np.asarray(robust.global_light)[interior]
    print(f"direct light {np.median(d):.1f} (true {true_direct:.1f}); global light median error "
          f"{np.median(np.abs(g - true_global[interior])):.2f} of up to {true_global.max():.1f} grey levels")  # fmt: skip
    # The max and min of 8 samples with 1 grey level of noise sit ~1.4 levels out: L_d reads ~3 high,
    # L_g ~3 low (Nayar's estimate is biased by noise; averaging more images would not remove it).
    assert abs(np.median(d) - true_direct) < 4.0
    assert np.median(np.abs(g - true_global[interior])) < 4.0


def test_direct_global_formulas():
    # L_max = L_d + (1 + b) L_g / 2, L_min = b L_d + (1 + b) L_g / 2 invert to the given L_d, L_g.
    ld, lg, b = 40.0, 25.0, 0.2
    stack = np.array([ld + (1 + b) * lg / 2, b * ld + (1 + b) * lg / 2, 30.0])[:, None, None]
    direct, global_light = separate_direct_global(stack, b)
    assert np.allclose([float(direct[0, 0]), float(global_light[0, 0])], [ld, lg])
    with pytest.raises(ValueError, match="black_level"):
        separate_direct_global(stack, 1.0)


def _lit_patterns(width=100, height=37, ambient=20.0, gain=200.0):
    images, manifest = gray_code_patterns(width, height)
    return np.round(ambient + gain * images / 255.0).astype(np.uint8), manifest


def test_bit_depths_decode_alike():
    images, manifest = _lit_patterns()
    u, v = np.meshgrid(np.arange(100), np.arange(37))
    ref = decode_gray(images, manifest, min_contrast=10.0)
    assert np.array_equal(np.asarray(ref.u), u) and np.array_equal(np.asarray(ref.v), v)
    for stack, full_scale in ((images.astype(np.uint16) * 257, None), (images.astype(np.uint16) * 16, 4080.0),
                              (images.astype(np.float32), None)):  # fmt: skip
        other = decode_gray(stack, manifest, min_contrast=10.0, full_scale=full_scale)
        assert np.array_equal(np.asarray(other.u), np.asarray(ref.u))
        assert np.allclose(np.asarray(other.confidence), np.asarray(ref.confidence), atol=1e-6)
    # Thresholds are in 8-bit levels whatever the depth: 200 levels of contrast pass 150, fail 250.
    deep = images.astype(np.uint16) * 257
    assert np.all(np.asarray(decode_gray(deep, manifest, 150.0, 20.0).valid))
    assert not np.any(np.asarray(decode_gray(deep, manifest, 250.0, 20.0).valid))
    with pytest.raises(ValueError, match="full_scale"):
        decode_gray(images.astype(np.int32), manifest)


def test_subsets_of_images():
    images, manifest = _lit_patterns()
    u = np.meshgrid(np.arange(100), np.arange(37))[0]
    entries = manifest.images
    # A bit shown only by its complement decodes against white and black.
    keep = [i for i, e in enumerate(entries) if not (e.bit == 4 and not e.inverted)]
    assert np.array_equal(np.asarray(decode_gray(images[keep], _subset(manifest, keep)).u), u)
    # Without white and black, a bit missing its complement ends the usable bits: 4-px stripes.
    keep = [i for i, e in enumerate(entries) if e.role == "gray" and not (e.bit == 1 and e.inverted)]
    coarse = decode_gray(images[keep], _subset(manifest, keep))
    assert np.array_equal(np.asarray(coarse.u), np.minimum((u // 4) * 4 + 1.5, 98.5))
    assert np.all(np.asarray(coarse.valid))


@settings(max_examples=12, deadline=None)
@given(
    finest=st.tuples(st.integers(0, 3), st.integers(0, 3)),
    drop=st.sets(st.integers(0, 27), max_size=10),
    white_black=st.booleans(),
    deep=st.booleans(),
)
def test_any_subset_decodes_to_its_stripe(finest, drop, white_black, deep):
    """Drop each axis' ``finest`` bits and any images in ``drop`` (a Gray image or a complement):
    every pixel decodes to the centre of the stripe its usable bits name, or the set is refused."""
    images, manifest = _lit_patterns(100, 37)
    stack = images.astype(np.uint16) * 257 if deep else images
    entries = manifest.images
    keep = [i for i, e in enumerate(entries)
            if (e.role == "gray" or white_black) and i not in drop
            and not (e.role == "gray" and e.bit < finest[e.axis == "y"])]  # fmt: skip
    white_black = 0 in keep and 1 in keep  # either may have been dropped
    grid = dict(zip("xy", np.meshgrid(np.arange(100), np.arange(37)), strict=True))
    try:
        decoded = decode_gray(stack[keep], _subset(manifest, keep))
    except ValueError as error:
        assert "most significant" in str(error)
        return
    for axis, value in (("x", decoded.u), ("y", decoded.v)):
        have = {(e.bit, e.inverted) for i, e in enumerate(entries) if i in keep and e.axis == axis}
        if not have:  # no image of this axis left: no coordinate
            assert np.all(np.isnan(np.asarray(value)))
            continue
        size = 100 if axis == "x" else 37
        lowest = max(size - 1, 1).bit_length()  # the first bit the decoder could not use
        for bit in reversed(range(lowest)):
            if not (
                {(bit, False), (bit, True)} <= have or (have & {(bit, False), (bit, True)} and white_black)
            ):
                break
            lowest = bit
        true = grid[axis]
        stripe = (true >> lowest) << lowest
        assert np.array_equal(
            np.asarray(value), 0.5 * (stripe + np.minimum(stripe + (1 << lowest) - 1, size - 1))
        )


def test_shadow_confidence_and_undecodable():
    images, manifest = gray_code_patterns(64, 48)
    light = images.astype(np.float64) / 255.0
    finest = [i for i, e in enumerate(manifest.images) if e.axis == "x" and e.bit == 0]
    light[finest] = 0.25 + 0.5 * light[finest]  # defocused finest stripes: half the contrast
    gain = np.full((48, 64), 200.0)  # columns 32-63: well lit
    gain[:, :16] = 0.0  # a cast shadow: ambient light only
    gain[:, 16:24] = 15.0  # a surface too dark: white − black = 15 < min_lit_contrast
    gain[:, 24:32] = 40.0  # lit, but the finest bit's margin is 20 < min_contrast
    stack = np.round(30 + gain * light).astype(np.uint8)
    decoded = decode_gray(stack, manifest, min_contrast=25.0, min_lit_contrast=20.0)
    shadow, valid = np.asarray(decoded.shadow), np.asarray(decoded.valid)
    confidence = np.asarray(decoded.confidence)
    assert shadow[:, :24].all() and not shadow[:, 24:].any() and not valid[:, :24].any()
    assert (
        np.asarray(decoded.undecodable)[:, 24:32].all() and not np.asarray(decoded.undecodable)[:, 32:].any()
    )
    # Confidence: the weakest bit's margin over white − black, 100 / 200 on the finest bit.
    assert valid[:, 32:].all() and np.allclose(confidence[:, 32:], 0.5, atol=0.01)
    assert np.all(confidence[shadow] == 0)


def test_decode_quality_measures():
    v, u = np.mgrid[0:50, 0:60].astype(np.float32)
    valid = np.ones(u.shape, bool)
    q = decode_quality(0.8 * u + 3, 0.7 * v, valid)
    assert float(q.coverage) == 1.0 and np.allclose(np.asarray(q.smoothness_px), 0, atol=1e-5)
    bad = (0.8 * u + 3).copy()
    bad[10, 10] += 50  # one wrong code: 3 second differences along x, 3 along y jump
    q = decode_quality(bad, 0.7 * v, valid, region=u < 30)
    assert float(q.coverage) == 1.0 and np.isclose(float(q.outliers[0]), 6 / (2 * 30 * 50 - 2 * 50 - 2 * 30))
    assert float(q.outliers[1]) == 0.0


def test_decode_cli_writes_maps_and_summary(tmp_path, capsys):
    images, manifest = _lit_patterns(64, 48)
    capture = tmp_path / "capture"
    (capture / "view_00").mkdir(parents=True)
    for image, entry in zip(images, manifest.images, strict=True):
        cv2.imwrite(str(capture / "view_00" / entry.file), image.astype(np.uint16) * 257)  # 16-bit PNGs
    save(CaptureManifest(64, 48, {"kind": "chessboard"}, manifest, ["view_00"]), capture / "capture.json")
    out = tmp_path / "decoded"
    assert main(["decode", str(capture), "--out", str(out), "--robust", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == json.loads((out / "decode.json").read_text())
    view = summary["views"][0]
    assert (
        view["bit_depth"] == 16 and view["coverage"] == 1.0 and view["smoothness_px"] == {"u": 0.0, "v": 0.0}
    )
    proj_map = np.load(out / "view_00" / "map.npy", allow_pickle=False)
    assert proj_map.dtype == np.float32 and proj_map.shape == (48, 64, 2)
    assert np.array_equal(proj_map[..., 0], np.meshgrid(np.arange(64), np.arange(48))[0])
    for name in ("valid.png", "confidence.png", "map.png"):
        assert cv2.imread(str(out / "view_00" / name)) is not None
    assert np.load(out / "view_00" / "direct.npy", allow_pickle=False).shape == (48, 64)
    # A patterns folder holding the camera images is one view; errors are one line, exit 2.
    save(manifest, capture / "view_00" / "patterns.json")
    assert main(["decode", str(capture / "view_00"), "--out", str(tmp_path / "one")]) == 0
    assert (tmp_path / "one" / "map.npy").exists()
    assert main(["decode", str(capture), "--out", str(out), "--view", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
