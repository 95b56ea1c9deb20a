"""Leave-one-pose-out prediction of the projector corners on kamino410/procam-calibration's sample.

Run: ``.venv/bin/python -m experiments.kamino410_cross_validation [--sample DIR] [--simulated]
[--out experiments]``. Writes ``kamino410_cross_validation.md`` to the output folder; the committed
``experiments/kamino410_cross_validation.md`` records one run.

The sample as upstream ships it (``sample_data/capture_0..4``, 42 images each in OpenCV
``GrayCodePattern(1024, 768)`` order, 9×7 chessboard of 75 mm squares) is calibrated exactly as a user
would: ``diffprocam calibrate procam sample_data/ --layout opencv-graycode --projector 1024x768
--board 9x7 --square 0.075 --cross-validate``, i.e. :func:`~diffprocam.pipelines.import_opencv_graycode`
into a temporary folder, then :func:`~diffprocam.pipelines.calibrate_procam` with
``cross_validation=True``: each pose in turn is left out, the rig re-fitted on the other four, the
held-out pose's board pose fitted from its camera corners alone with the rig fixed, and its projector
corners predicted; the RMS of those predictions (projector px) is the number. Upstream reports no
held-out figure, only its fit's RMS (``SOURCE.md``: camera 0.316 px, projector 0.346 px, stereo 0.575 px
re-run on the full sample; the shipped ``calibration_result.xml`` says 0.857 px, stale).

``--sample`` defaults to ``DIFFPROCAM_PROCAM_SAMPLE``, else the shared data's copy; that copy is a
subset (one pose with patterns), which cannot be cross-validated: the script then says so. With
``--simulated`` it also runs the same command on a simulated capture written in the same OpenCV layout
(the simulator's default rig at scale 0.4, 5 poses), whose truth is known.
"""

import argparse
import datetime
import os
import pathlib
import shutil
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import diffprocam  # noqa: E402
from diffprocam.boards import Board  # noqa: E402
from diffprocam.pipelines import CaptureImportError, calibrate_procam, import_opencv_graycode  # noqa: E402
from diffprocam.structured_light import gray_code_patterns, opencv_graycode_manifest  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
UPSTREAM = {"camera": 0.316, "projector": 0.346, "stereo": 0.575}


def _default_sample() -> pathlib.Path:
    data = pathlib.Path(os.environ.get("DIFFPROCAM_DATA", ROOT.parent / "shared" / "data"))
    return pathlib.Path(
        os.environ.get("DIFFPROCAM_PROCAM_SAMPLE", data / "procam-calibration" / "sample_data")
    )


def _run(src: pathlib.Path, projector_size, board: Board, work: pathlib.Path) -> dict:
    """Import + calibrate + leave-one-pose-out, as ``calibrate procam --layout ... --cross-validate``."""
    started = time.perf_counter()
    manifest = import_opencv_graycode(src, projector_size, board, work / "capture")
    enough = len(manifest.views) >= 3  # leave-one-out re-fits the rig on the others: at least 2 of them
    rig = calibrate_procam(work / "capture", cross_validation=True) if enough else None
    seconds = time.perf_counter() - started
    return {"views": list(manifest.views), "skipped": [s["view"] for s in manifest.extra["import"]["skipped"]],
            "rig": rig, "seconds": seconds}  # fmt: skip


def _simulated_sample(root: pathlib.Path) -> tuple[pathlib.Path, tuple[int, int]]:
    """A simulated 5-pose capture stored as upstream stores one: ``capture_N/graycode_XX.png``."""
    width, height = 512, 320  # the default rig's projector at scale 0.4
    patterns = root / "patterns"
    patterns.mkdir(parents=True)
    manifest = opencv_graycode_manifest(width, height)
    images, ours = gray_code_patterns(width, height)
    by_role = {
        (e.role, e.axis, e.bit, e.inverted): image for e, image in zip(ours.images, images, strict=True)
    }
    for entry in manifest.images:
        cv2.imwrite(str(patterns / entry.file), by_role[(entry.role, entry.axis, entry.bit, entry.inverted)])
    diffprocam.save(manifest, patterns)
    diffprocam.simulate_procam_capture(root / "simulated", views=5, scale=0.4, seed=3, patterns=patterns)
    src = root / "sample_data"
    src.mkdir()
    for i in range(5):
        shutil.copytree(root / "simulated" / f"view_{i:02d}", src / f"capture_{i}")
    return src, (width, height)


def _rows(result: dict) -> list[str]:
    rig = result["rig"]
    cv = (rig.extra or {}).get("cross_validation")
    held = ", ".join(f"{e:.3f}" for e in cv["per_view_px"]) if cv else "—"
    total = f"{cv['held_out_projector_rms_px']:.3f}" if cv else "—"
    return [f"| poses used | {len(result['views'])} ({', '.join(result['views'])}) |",
            f"| poses skipped | {', '.join(result['skipped']) or 'none'} |",
            f"| fit RMS camera / projector | {rig.rms_px['camera']:.3f} / {rig.rms_px['projector']:.3f} px |",
            f"| held-out projector corners, RMS over poses | {total} px |",
            f"| held-out RMS per pose | {held} px |",
            f"| projector fx, fy, cx, cy | {float(rig.projector.fx):.1f}, {float(rig.projector.fy):.1f}, "
            f"{float(rig.projector.cx):.1f}, {float(rig.projector.cy):.1f} |",
            f"| import + calibration + cross-validation | {result['seconds']:.1f} s |"]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sample", type=pathlib.Path, default=_default_sample(), help="upstream's sample_data/"
    )
    parser.add_argument(
        "--simulated", action="store_true", help="also a simulated capture in the same layout"
    )
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "experiments")
    args = parser.parse_args()
    lines = ["# Leave-one-pose-out projector corners on kamino410/procam-calibration's sample", "",
             f"Recorded run of `python -m experiments.kamino410_cross_validation{' --simulated' if args.simulated else ''}` "
             f"({datetime.date.today().isoformat()}, shared 2-core CPU, float64). Method: the script's docstring.", "",
             "## The real sample", "", f"Source: `{args.sample}`.", ""]  # fmt: skip
    board = Board.parse("9x7", square_m=0.075)
    with tempfile.TemporaryDirectory() as work:
        work = pathlib.Path(work)
        try:
            result = _run(args.sample, (1024, 768), board, work / "real")
        except (CaptureImportError, ValueError) as error:
            result, reason = None, str(error)
        if result is not None and result["rig"] is not None:
            lines += ["| | ours |", "|---|---|", *_rows(result), "",
                      f"Upstream (SOURCE.md, its calibrate.py re-run on the full sample): camera {UPSTREAM['camera']} px, "
                      f"projector {UPSTREAM['projector']} px, stereo {UPSTREAM['stereo']} px (fit RMS; upstream "
                      "reports no held-out error).", ""]  # fmt: skip
        else:
            if result is not None:
                reason = (f"only {len(result['views'])} pose(s) hold a decodable pattern set ({', '.join(result['views'])}); "
                          f"skipped: {', '.join(result['skipped'])}")  # fmt: skip
            lines += [f"**Not measured here**: {reason}. The shared copy keeps the Gray-code images of one pose only "
                      "(SOURCE.md: the full 5 × 42 images, 129 MB, stay upstream), and leave-one-pose-out needs at "
                      "least 3 poses with patterns. Run again with `--sample` (or `DIFFPROCAM_PROCAM_SAMPLE`) set to "
                      "upstream's full `sample_data/`.", "",
                      f"Upstream's own figures to compare with then (SOURCE.md, its calibrate.py re-run on the full sample): "
                      f"camera {UPSTREAM['camera']} px, projector {UPSTREAM['projector']} px, stereo {UPSTREAM['stereo']} px "
                      "fit RMS; upstream reports no held-out error.", ""]  # fmt: skip
        if args.simulated:
            src, size = _simulated_sample(work / "simulated")
            result = _run(src, size, Board.parse("9x6", square_m=0.03), work / "simulated_run")
            truth = diffprocam.load(work / "simulated" / "simulated" / "truth.json")
            error = np.abs(np.array([float(result["rig"].projector.fx) - float(truth.projector.fx),
                                     float(result["rig"].projector.cy) - float(truth.projector.cy)]))  # fmt: skip
            lines += ["## A simulated capture in the same layout", "",
                      f"The simulator's default rig at scale 0.4 (camera 512×384, projector {size[0]}×{size[1]}, "
                      "9×6 board of 30 mm, camera noise σ = 1 grey level), 5 poses written as "
                      "`capture_N/graycode_XX.png` and imported with `--layout opencv-graycode`.", "",
                      "| | ours |", "|---|---|", *_rows(result),
                      f"| projector fx, cy − truth | {error[0]:.2f}, {error[1]:.2f} px |", ""]  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "kamino410_cross_validation.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
