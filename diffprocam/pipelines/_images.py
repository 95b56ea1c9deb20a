"""Reading the camera images of a capture: grey, 8 or 16 bits as stored, sizes checked."""

import pathlib

import cv2
import numpy as np


class CaptureImageError(ValueError):
    """A capture image that is missing, unreadable, or does not match the others."""


def read_grey(path: pathlib.Path) -> np.ndarray:
    """An image file as a 2-D grey array, keeping 8 or 16 bits (colour → luminance)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise CaptureImageError(f"{path}: missing or not an image")
    if image.ndim == 3:
        image = cv2.cvtColor(image[..., :3], cv2.COLOR_BGR2GRAY)
    if image.dtype not in (np.uint8, np.uint16):
        raise CaptureImageError(f"{path}: expected an 8- or 16-bit image, got {image.dtype}")
    return image


def read_view_images(folder: pathlib.Path, patterns) -> np.ndarray:
    """The camera image of every pattern of ``patterns`` (a
    :class:`~diffprocam.structured_light.PatternManifest`) found in ``folder``: ``(N, H, W)``, uint8 or
    uint16 as stored."""
    images = [read_grey(pathlib.Path(folder) / entry.file) for entry in patterns.images]
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise CaptureImageError(f"{folder}: images of different sizes {sorted(shapes)}")
    dtypes = {im.dtype.name for im in images}
    if len(dtypes) != 1:
        raise CaptureImageError(f"{folder}: images of different bit depths {sorted(dtypes)}")
    return np.stack(images)


def write_image(path: pathlib.Path, image) -> None:
    """Write ``image`` (OpenCV's channel order) to ``path``, or raise ``OSError`` naming the file."""
    if not cv2.imwrite(str(path), np.asarray(image)):
        raise OSError(f"could not write {path}")
