"""Atomic saves: a failure at any point leaves the old file intact and no temporary file behind."""

import os

import numpy as np
import pytest

from diffprocam.io import Calibration, DirectCalibration, load, save
from diffprocam.io._atomic import atomic_write_text
from diffprocam.models import Camera


class Unserialisable:
    def __float__(self):
        raise RuntimeError("boom while serialising")


def old_file(tmp_path):
    path = tmp_path / "camera.json"
    save(Camera(500.0, 500.0, 320.0, 240.0, 640, 480), path)
    return path, path.read_bytes()


def test_failed_rename_keeps_the_old_file(tmp_path, monkeypatch):
    path, before = old_file(tmp_path)

    def failing_replace(src, dst):
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk on fire"):
        save(Camera(600.0, 600.0, 320.0, 240.0, 640, 480), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.json"]


def test_failure_while_writing_keeps_the_old_file(tmp_path, monkeypatch):
    path, before = old_file(tmp_path)

    def failing_fsync(fd):
        raise OSError("I/O error")

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="I/O error"):
        atomic_write_text(path, "half")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.json"]


def test_failure_while_serialising_writes_nothing(tmp_path):
    path, before = old_file(tmp_path)
    calibration = Calibration(
        Camera(500.0, 500.0, 320.0, 240.0, 640, 480), rms_px={"camera": Unserialisable()}
    )
    with pytest.raises(RuntimeError, match="boom"):
        save(calibration, path)
    with pytest.raises(ValueError, match="cannot write a set"):
        save(DirectCalibration(np.ones((3, 4)), 8, 8, extra={"bad": {1, 2}}), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.json"]


def test_missing_folder_is_an_oserror_and_leaves_nothing(tmp_path):
    with pytest.raises(OSError):
        save(Camera(500.0, 500.0, 320.0, 240.0, 640, 480), tmp_path / "no" / "camera.json")
    assert list(tmp_path.iterdir()) == []


def test_new_files_get_normal_permissions(tmp_path):
    path = tmp_path / "camera.json"
    save(Camera(500.0, 500.0, 320.0, 240.0, 640, 480), path)
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert load(path).camera.width == 640
