"""``load`` and ``save``: one entry point for every file kind, dispatching on ``"format"`` and extension."""

import pathlib
import re

from ..structured_light import CaptureManifest, PatternManifest
from ._atomic import atomic_write_text
from ._calibration import FORMAT as CALIBRATION_FORMAT
from ._calibration import Calibration, calibration_from_json, calibration_to_json
from ._capture import FILE_NAME as CAPTURE_FILE_NAME
from ._capture import FORMAT as CAPTURE_FORMAT
from ._capture import capture_from_json, capture_to_json
from ._direct import FORMAT as DIRECT_FORMAT
from ._direct import DirectCalibration, direct_from_json, direct_to_json
from ._errors import FileFormatError
from ._jsonfile import dumps_json, read_json_object
from ._ofx_kinect_projector import is_ofx_kinect_projector, read_ofx_kinect_projector
from ._opencv_storage import read_opencv, write_opencv
from ._patterns import FORMAT as PATTERNS_FORMAT
from ._patterns import patterns_from_json, patterns_to_json
from ._procam_camera_config import is_procam_camera_config, procam_camera_config_from_json
from ._roomalive import is_roomalive_ensemble, read_roomalive_ensemble
from ._ros_camera_info import read_ros_camera_info, write_ros_camera_info
from ._textfile import read_text
from ._trifocal import FORMAT as TRIFOCAL_FORMAT
from ._trifocal import TrifocalCalibration, trifocal_from_json, trifocal_to_json
from ._validate import Field

PATTERNS_FILE_NAME = "patterns.json"

# format name -> (record type, reader, writer)
_JSON_FORMATS = {
    CALIBRATION_FORMAT: (Calibration, calibration_from_json, calibration_to_json),
    DIRECT_FORMAT: (DirectCalibration, direct_from_json, direct_to_json),
    TRIFOCAL_FORMAT: (TrifocalCalibration, trifocal_from_json, trifocal_to_json),
    PATTERNS_FORMAT: (PatternManifest, patterns_from_json, patterns_to_json),
    CAPTURE_FORMAT: (CaptureManifest, capture_from_json, capture_to_json),
}
FORMATS = tuple(_JSON_FORMATS)
"""The JSON formats this build reads and writes."""

TARGETS = ("json", "opencv-yaml", "opencv-xml", "ros")
"""What :func:`save` can write (``to=``); OpenCV and ROS files hold one camera."""

_FORMAT_NAME = re.compile(r"^(diffprocam\.[a-z_]+)/(\d+)$")


def _check_format(root: Field) -> str:
    field = root.get("format")
    name = field.string(max_length=200)
    if name in _JSON_FORMATS:
        return name
    reads = ", ".join(FORMATS)
    match = _FORMAT_NAME.match(name)
    known_versions = [f for f in FORMATS if match and f.startswith(match.group(1) + "/")]
    if known_versions:
        raise field.error(
            f"{name} is not supported by this build, which reads {', '.join(known_versions)}"
            " (was the file written by a newer diffprocam?)"
        )
    raise field.error(f"unknown format {name!r}; this build reads {reads}")


def _resolve_folder(path: pathlib.Path) -> pathlib.Path:
    for name in (CAPTURE_FILE_NAME, PATTERNS_FILE_NAME):
        if (path / name).is_file():
            return path / name
    raise FileFormatError(path, "", f"a folder without {CAPTURE_FILE_NAME} or {PATTERNS_FILE_NAME}")


def _is_ros_camera_info(text: str) -> bool:
    if text.lstrip().startswith("%YAML") or "!!opencv-matrix" in text:
        return False
    return (
        re.search(r"^camera_matrix\s*:", text, re.MULTILINE) is not None
        and re.search(r"^\s*rows\s*:", text, re.MULTILINE) is not None
    )


def load(path, **options):
    """Read any file this package knows, returning its record.

    ``*.json`` files dispatch on their ``"format"`` key (:data:`FORMATS`; procam-calibration's
    ``camera_config.json`` is recognised by its keys); ``*.yml``/``*.yaml``/``*.xml``
    are OpenCV FileStorage, ROS ``camera_info`` or RoomAlive ensemble files (told apart by content) and
    give a :class:`Calibration`; an ofxKinectProjectorToolkit ``calibration.xml`` gives a
    :class:`DirectCalibration`. A folder means its ``capture.json`` (or ``patterns.json``).

    **Arguments:** ``options`` go to the reader: ``projector_size=(W, H)`` and ``translation_unit="mm"``
    for procam-calibration results (:func:`read_opencv`); ``kinect=`` and ``projector=`` (device names)
    for RoomAlive ensembles (:func:`read_roomalive_ensemble`); ``projector_size=(W, H)``,
    ``depth_camera=`` (a camera, a file of one, or ``(fx, fy, cx, cy)``) and ``depth_world=`` for
    ofxKinectProjectorToolkit files (:func:`~diffprocam.io._ofx_kinect_projector.read_ofx_kinect_projector`).

    **Raises:** :class:`FileFormatError` naming the file, the field and what was expected.
    """
    path = pathlib.Path(path)
    if path.is_dir():
        path = _resolve_folder(path)
    if path.suffix.lower() in (".yml", ".yaml", ".xml"):
        text = read_text(path)
        if path.suffix.lower() == ".xml" and is_roomalive_ensemble(text):
            return read_roomalive_ensemble(path, **options)
        if path.suffix.lower() == ".xml" and is_ofx_kinect_projector(text):
            if isinstance(options.get("depth_camera"), str | pathlib.Path):
                options["depth_camera"] = load(options["depth_camera"])
            return read_ofx_kinect_projector(path, **options)
        if path.suffix.lower() != ".xml" and _is_ros_camera_info(text):
            if options:
                raise TypeError(f"ROS camera_info files take no options, got {', '.join(options)}")
            return read_ros_camera_info(path)
        return read_opencv(path, **options)
    if options:
        raise TypeError(f"diffprocam JSON files take no options, got {', '.join(options)}")
    root = Field(str(path), "", read_json_object(path))
    if is_procam_camera_config(root):
        return procam_camera_config_from_json(root)
    _, reader, _ = _JSON_FORMATS[_check_format(root)]
    return reader(root)


def _as_record(obj):
    if isinstance(
        obj, Calibration | DirectCalibration | TrifocalCalibration | PatternManifest | CaptureManifest
    ):
        return obj
    from ..models import Camera, ProcamRig

    if isinstance(obj, ProcamRig):
        return Calibration.from_rig(obj)
    if isinstance(obj, Camera):
        return Calibration(obj)
    return obj


def target_for(path) -> str:
    """The :data:`TARGETS` entry a file name implies (``.json``, ``.xml``, ``.yml``/``.yaml``)."""
    suffix = pathlib.Path(path).suffix.lower()
    targets = {".json": "json", ".xml": "opencv-xml", ".yml": "opencv-yaml", ".yaml": "opencv-yaml"}
    if suffix not in targets:
        raise ValueError(
            f"{path}: cannot tell the format from the extension {suffix!r}; choose one of {', '.join(TARGETS)}"
        )
    return targets[suffix]


def save(obj, path, *, to: str | None = None, device: str | None = None) -> None:
    """Write a record atomically (temp file in the same folder, fsync, rename).

    **Arguments:**
    - ``obj``: a :class:`Calibration`, :class:`DirectCalibration`, :class:`TrifocalCalibration`,
      :class:`PatternManifest`, :class:`CaptureManifest`, or a ``Camera``/``ProcamRig`` (saved as a
      :class:`Calibration`).
    - ``path``: the file; for a manifest a folder means ``FOLDER/capture.json`` / ``FOLDER/patterns.json``.
    - ``to``: one of :data:`TARGETS`; by default from the extension (``.yml``/``.yaml``: OpenCV YAML;
      ROS ``camera_info`` only when asked for).
    - ``device``: ``"camera"`` or ``"projector"``: which device of a rig an OpenCV or ROS file gets.

    **Raises:** ``TypeError`` for an object this package cannot write; ``ValueError`` for one that does
    not fit the target (NaN values, a rig to a one-camera format without ``device``). Nothing is written then.
    """
    record = _as_record(obj)
    path = pathlib.Path(path)
    if isinstance(record, CaptureManifest | PatternManifest) and path.is_dir():
        path = path / (CAPTURE_FILE_NAME if isinstance(record, CaptureManifest) else PATTERNS_FILE_NAME)
    to = to or target_for(path)
    if to not in TARGETS:
        raise ValueError(f"to: expected one of {', '.join(TARGETS)}, got {to!r}")
    if to == "json":
        for record_type, _, writer in _JSON_FORMATS.values():
            if isinstance(record, record_type):
                atomic_write_text(path, dumps_json(writer(record)))
                return
        raise TypeError(f"cannot save a {type(obj).__name__}")
    if not isinstance(record, Calibration):
        raise TypeError(f"{to} files hold a camera; cannot save a {type(obj).__name__} there")
    device = _pick_device(record, device, to)
    camera = record.camera_parameters if device == "camera" else record.projector_parameters
    if to == "ros":
        write_ros_camera_info(camera, path, camera_name=device)
    else:
        rms = (record.rms_px or {}).get(device)
        write_opencv(camera, path, xml=to == "opencv-xml", rms_px=rms)


def _pick_device(record: Calibration, device: str | None, to: str) -> str:
    if device is None:
        if record.projector_parameters is not None:
            raise ValueError(
                f"{'a ROS' if to == 'ros' else 'an OpenCV'} file holds one device and this calibration has"
                " a camera and a projector:"
                " choose one (device='camera' or 'projector'; command line: --device)"
            )
        return "camera"
    if device not in ("camera", "projector"):
        raise ValueError(f"device: expected 'camera' or 'projector', got {device!r}")
    if device == "projector" and record.projector_parameters is None:
        raise ValueError("device='projector': this calibration holds a camera only")
    return device
