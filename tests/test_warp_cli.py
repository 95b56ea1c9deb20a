"""``diffprocam warp``: files in, projector image out; one clear line on bad input."""

import json

import cv2
import numpy as np
import warp_scenes as ws

from diffprocam.cli import main
from diffprocam.io import Calibration, save


def test_warp_command_end_to_end(tmp_path, capsys):
    rig = ws.make_rig((128, 106), (320, 200))
    save(Calibration.from_rig(rig), tmp_path / "rig.json")
    depth = ws.render_depth(rig, ws.make_scene())
    cv2.imwrite(str(tmp_path / "depth.png"), np.round(depth * 1000).astype(np.uint16))
    cv2.imwrite(str(tmp_path / "content.png"), ws.content_image(256, 212))
    args = ["warp", "--calib", str(tmp_path / "rig.json"), "--depth", str(tmp_path / "depth.png"),
            "--depth-scale", "0.001", "--image", str(tmp_path / "content.png"), "--out", str(tmp_path / "p.png")]  # fmt: skip
    assert main([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    out = cv2.imread(str(tmp_path / "p.png"), cv2.IMREAD_UNCHANGED)
    assert out.shape == (200, 320, 3) and summary["projector"] == [320, 200]
    assert summary["non_black_fraction"] > 0.8
    # Wrong inputs: exit 2 with one line naming the problem.
    cv2.imwrite(str(tmp_path / "rgb_depth.png"), np.zeros((106, 128, 3), np.uint8))
    bad = list(args)
    bad[bad.index("--depth") + 1] = str(tmp_path / "rgb_depth.png")
    assert main(bad) == 2
    assert "expected a single-channel depth image" in capsys.readouterr().err
    bad[bad.index("--depth") + 1] = str(tmp_path / "missing.png")
    assert main(bad) == 2
    assert "--depth: no such file" in capsys.readouterr().err
    (tmp_path / "not_an_image.png").write_bytes(b"not a PNG")
    bad[bad.index("--depth") + 1] = str(tmp_path / "not_an_image.png")
    assert main(bad) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main([*args, "--projector", "12by8"]) == 2
    assert "--projector: expected WxH" in capsys.readouterr().err
