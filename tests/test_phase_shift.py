"""Phase shift refines Gray codes to sub-pixel projector coordinates (synthetic camera of a tilted plane)."""

import numpy as np
import pytest

from diffprocam.structured_light import (
    PatternManifest,
    decode_gray,
    gray_code_patterns,
    phase_shift_patterns,
    refine_with_phase,
)

PROJECTOR = (200, 150)


def _observe(patterns, pu, pv, gamma, rng):
    """What a camera records: each pattern evaluated at the continuous projector position (linear
    interpolation between columns/rows), through the projector's gamma, plus ambient and noise."""
    images = []
    for p in patterns.astype(np.float64):
        u0 = np.clip(np.floor(pu).astype(int), 0, PROJECTOR[0] - 2)
        v0 = np.clip(np.floor(pv).astype(int), 0, PROJECTOR[1] - 2)
        fu, fv = pu - u0, pv - v0
        value = ((p[v0, u0] * (1 - fu) + p[v0, u0 + 1] * fu) * (1 - fv)
                 + (p[v0 + 1, u0] * (1 - fu) + p[v0 + 1, u0 + 1] * fu) * fv)  # fmt: skip
        light = 15.0 + 200.0 * (value / 255.0) ** gamma
        images.append(np.clip(np.round(light + rng.normal(0, 1.0, light.shape)), 0, 255))
    return np.stack(images).astype(np.uint8)


@pytest.mark.parametrize("steps", [4, 8])
def test_phase_refines_gray_codes(steps):
    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:120, 0:160].astype(np.float64)
    w = 1.0 + 4e-4 * u
    pu, pv = (1.1 * u + 0.05 * v + 9.3) / w, (0.02 * u + 1.1 * v + 6.1) / w
    gray, gray_manifest = gray_code_patterns(*PROJECTOR)
    phase, phase_manifest = phase_shift_patterns(*PROJECTOR, period=16, steps=steps)
    manifest = PatternManifest("graycode+phase", *PROJECTOR, gray_manifest.images + phase_manifest.images)
    images = _observe(np.concatenate([gray, phase]), pu, pv, 2.2, rng)
    coarse = decode_gray(images, manifest)
    fu, fv, valid, amplitude = refine_with_phase(images, manifest, coarse.u, coarse.v, coarse.valid)
    fu, fv, valid = np.asarray(fu), np.asarray(fv), np.asarray(valid)
    inner = (pu > 2) & (pu < PROJECTOR[0] - 3) & (pv > 2) & (pv < PROJECTOR[1] - 3)
    gray_err = np.hypot(np.asarray(coarse.u) - pu, np.asarray(coarse.v) - pv)[
        inner & np.asarray(coarse.valid)
    ]
    phase_err = np.hypot(fu - pu, fv - pv)[inner & valid]
    assert valid[inner & np.asarray(coarse.valid)].mean() > 0.98  # phase keeps what Gray decoded
    assert float(np.min(np.asarray(amplitude)[inner])) > 20
    print(
        f"\nsteps {steps}: Gray RMS {np.sqrt(np.mean(gray_err**2)):.3f} px, phase RMS {np.sqrt(np.mean(phase_err**2)):.3f} px"
    )
    # Gray codes carry the ±0.5 px quantisation; 8 steps cancel the gamma's harmonics, 4 do not fully.
    assert np.sqrt(np.mean(gray_err**2)) > 0.25
    assert np.sqrt(np.mean(phase_err**2)) < (0.05 if steps == 8 else 0.1)


def test_phase_patterns_manifest_and_errors():
    images, manifest = phase_shift_patterns(64, 32, period=8, steps=3, axes=("x",))
    assert images.shape == (3, 32, 64) and images.dtype == np.uint8
    assert [e.extra["step"] for e in manifest.images] == [0, 1, 2]
    assert images[0, 0, 0] == 255 and images[0, 0, 4] == 0  # cos(0) = 1, cos(π) = −1
    with pytest.raises(ValueError, match="at least 3"):
        phase_shift_patterns(64, 32, steps=2)


def test_patterns_phase_cli_round_trips(tmp_path):
    from diffprocam.cli import main
    from diffprocam.io import load

    assert main(["patterns", "phase", "--projector", "64x32", "--out", str(tmp_path), "--steps", "4"]) == 0
    manifest = load(tmp_path / "patterns.json")
    phases = [e for e in manifest.images if e.role == "phase"]
    assert len(phases) == 8 and phases[3].extra == {"step": 3, "steps": 4, "period": 16}
    assert all((tmp_path / e.file).exists() for e in manifest.images)


def test_phase_refinement_is_bit_depth_independent():
    rng = np.random.default_rng(1)
    v, u = np.mgrid[0:40, 0:60].astype(np.float64)
    pu, pv = 1.3 * u + 0.1 * v + 5.2, 0.05 * u + 1.2 * v + 4.7
    gray, gray_manifest = gray_code_patterns(*PROJECTOR)
    phase, phase_manifest = phase_shift_patterns(*PROJECTOR, period=16, steps=4)
    manifest = PatternManifest("graycode+phase", *PROJECTOR, gray_manifest.images + phase_manifest.images)
    images = _observe(np.concatenate([gray, phase]), pu, pv, 1.0, rng)
    results = []
    for stack in (images, images.astype(np.uint16) * 257):
        coarse = decode_gray(stack, manifest)
        results.append(refine_with_phase(stack, manifest, coarse.u, coarse.v, coarse.valid))
    for a, b in zip(*results, strict=True):
        assert np.allclose(np.asarray(a), np.asarray(b), atol=1e-4, equal_nan=True)
    assert np.asarray(results[0][2]).mean() > 0.8  # 1.3 projector px per camera px blurs the finest bit
