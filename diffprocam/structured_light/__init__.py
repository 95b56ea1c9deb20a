"""Structured light: pattern sets and their manifests, decoding camera images into camera → projector
correspondences (Gray code, phase shift, direct/global separation), decode quality, and the circle and
checker patterns of projected-target calibration.

Pure functions over arrays; nothing here reads or writes files (:mod:`diffprocam.io` does).
"""

from ._checker import checker_pattern as checker_pattern
from ._circles import CircleDetection as CircleDetection
from ._circles import circle_correspondences as circle_correspondences
from ._circles import circle_patterns as circle_patterns
from ._circles import detect_circles as detect_circles
from ._decode_quality import DecodeQuality as DecodeQuality
from ._decode_quality import decode_quality as decode_quality
from ._direct_global import classify_bits_robust as classify_bits_robust
from ._direct_global import separate_direct_global as separate_direct_global
from ._gray_code import GrayDecoding as GrayDecoding
from ._gray_code import decode_gray as decode_gray
from ._gray_code import gray_code_bits as gray_code_bits
from ._gray_code import gray_code_patterns as gray_code_patterns
from ._gray_code import image_full_scale as image_full_scale
from ._gray_code import opencv_graycode_manifest as opencv_graycode_manifest
from ._manifest import CaptureManifest as CaptureManifest
from ._manifest import PatternImage as PatternImage
from ._manifest import PatternManifest as PatternManifest
from ._phase_shift import phase_shift_patterns as phase_shift_patterns
from ._phase_shift import refine_with_phase as refine_with_phase
