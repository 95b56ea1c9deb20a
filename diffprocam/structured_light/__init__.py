"""Structured light: pattern sets and their manifests, decoding camera images into camera → projector
correspondences (Gray code, phase shift, direct/global separation), decode quality, and the circle and
checker patterns of projected-target calibration.

Pure functions over arrays; nothing here reads or writes files (:mod:`diffprocam.io` does).
"""

from .._lazy import lazy_exports

# public name -> the module that defines it, imported on first use
_EXPORTS = {
    "checker_pattern": "._checker",
    "CircleDetection": "._circles",
    "circle_correspondences": "._circles",
    "circle_patterns": "._circles",
    "detect_circles": "._circles",
    "DecodeQuality": "._decode_quality",
    "decode_quality": "._decode_quality",
    "classify_bits_robust": "._direct_global",
    "separate_direct_global": "._direct_global",
    "GrayDecoding": "._gray_code",
    "decode_gray": "._gray_code",
    "gray_code_bits": "._gray_code",
    "gray_code_patterns": "._gray_code",
    "image_full_scale": "._gray_code",
    "opencv_graycode_manifest": "._gray_code",
    "CaptureManifest": "._manifest",
    "PatternImage": "._manifest",
    "PatternManifest": "._manifest",
    "phase_shift_patterns": "._phase_shift",
    "refine_with_phase": "._phase_shift",
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
