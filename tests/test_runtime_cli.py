"""``diffprocam live``: the simulated rig end to end with faults, JSON summary, and user errors."""

import argparse
import json

import numpy as np
import pytest

from diffprocam.cli import CommandError, live


def run_live(argv):
    parser = argparse.ArgumentParser(prog="diffprocam")
    live.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["live", *argv])
    return args.handler(args)


@pytest.mark.slow  # ~30 s on a loaded 2-core machine: rig and warp set-up, not the loop
def test_sim_with_faults_runs_300_frames_and_counts_every_fault(capsys):
    """The real pipeline (simulated Kinect-like rig at 1/8 size → spotlight + grid → Warper → null sink)."""
    code = run_live(["--source", "sim", "--sim-scale", "0.125", "--cycle", "6", "--fps", "150", "--frames", "300",
                     "--faults", "--json", "--log-every", "1"])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0
    lines = out.strip().splitlines()
    assert len(lines) == 1
    summary = json.loads(lines[0])
    assert {"frames", "fps", "latency_ms", "dropped", "errors"} <= set(summary)
    assert set(summary["latency_ms"]) == {"p50", "p95"}
    assert summary["frames"] == 300 and summary["errors"] == 0 and summary["fps"] > 0
    health, faults = summary["health"], summary["faults"]
    for kind in ("missing", "duplicated", "disconnects"):
        assert health[kind] == faults[kind] > 0, kind
    assert health["invalid_depth"] == faults["invalid_depth"] > 0
    assert health["late"] >= faults["late"] > 0  # a loaded machine can make more frames late, never fewer
    assert health["reconnects"] == health["disconnects"]
    assert err.count("live: ") >= 2 and "fps" in err


def test_sources_other_than_sim_need_a_calibration(tmp_path):
    import cv2

    (tmp_path / "depth").mkdir()
    cv2.imwrite(str(tmp_path / "depth" / "0000.png"), np.full((8, 8), 2000, np.uint16))
    with pytest.raises(CommandError, match="--calib FILE is required"):
        run_live(["--source", f"dir:{tmp_path}", "--frames", "5"])
    with pytest.raises(CommandError, match="positive"):
        run_live(["--frames", "0"])
