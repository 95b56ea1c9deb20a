"""procam-calibration's camera parameter file (``camera_config.json``, github.com/kamino410/procam-calibration).

```json
{"camera": {"P": [fx, 0, cx, 0, fy, cy, 0, 0, 1], "distortion": [k1, k2, p1, p2, k3], "width": 1280, "height": 960}}
```
``P`` is the 3×3 intrinsic matrix row by row (its ``calibrate.py`` reshapes it to 3×3 and hands it to
``cv2.solvePnP``), so pixels and distortion are OpenCV's. Keys it ignores are allowed, as upstream.
"""

from ._calibration import Calibration, device_from_arrays
from ._validate import Field


def is_procam_camera_config(root: Field) -> bool:
    """A JSON object without ``"format"`` whose ``camera`` holds ``P`` and ``distortion``."""
    camera = root.object().get("camera")
    return (
        "format" not in root.object()
        and isinstance(camera, dict)
        and "P" in camera
        and "distortion" in camera
    )


def procam_camera_config_from_json(root: Field) -> Calibration:
    camera = root.get("camera")
    P = camera.get("P")
    K = P.array(9).reshape(3, 3)
    dist = camera.get("distortion").array((4, 5, 8))
    width, height = camera.image_size()
    return Calibration(device_from_arrays(P, K, dist, width, height))
