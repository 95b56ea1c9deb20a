"""Runtime sources, sinks and contents: recorded folders, video files, PNG sinks, camera-space drawing."""

import cv2
import numpy as np
import pytest

from runtime import Frame, LiveLoop, MissingDependency, SourceExhausted, content
from runtime.sinks import DirectorySink, NullSink, VideoSink, identification_pattern, open_sink
from runtime.sources import DirectorySource, VideoSource, open_source


def write_recording(root, n=5, shape=(20, 24), colour=True, flat=False):
    rng = np.random.default_rng(0)
    depth_dir = root if flat else root / "depth"
    colour_dir = root if flat else root / "colour"
    depth_dir.mkdir(parents=True, exist_ok=True)
    colour_dir.mkdir(parents=True, exist_ok=True)
    raws, rgbs = [], []
    for k in range(n):
        raw = rng.integers(0, 4000, shape).astype(np.uint16)
        raw[0, 0] = 0
        cv2.imwrite(str(depth_dir / f"{'depth_' if flat else ''}{k:04d}.png"), raw)
        raws.append(raw)
        if colour:
            rgb = rng.integers(0, 256, (*shape, 3)).astype(np.uint8)
            cv2.imwrite(
                str(colour_dir / f"{'colour_' if flat else ''}{k:04d}.png"),
                cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
            )
            rgbs.append(rgb)
    return raws, rgbs


@pytest.mark.parametrize("flat", [False, True])
def test_directory_source_reads_depth_in_metres_and_rgb(tmp_path, flat):
    raws, rgbs = write_recording(tmp_path, flat=flat)
    source = DirectorySource(tmp_path, depth_scale=0.001, fps=None, loop=False)
    assert source.camera_size == (24, 20)
    for k in range(5):
        frame = source.read()
        assert frame.index == k
        np.testing.assert_allclose(frame.depth, raws[k] * np.float32(0.001), rtol=1e-6)
        assert frame.depth[0, 0] == 0 and frame.depth.dtype == np.float32
        np.testing.assert_array_equal(frame.colour, rgbs[k])
    with pytest.raises(SourceExhausted):
        source.read()


def test_directory_source_loops_and_checks_its_input(tmp_path):
    write_recording(tmp_path / "a", n=3, colour=False)
    source = open_source(f"dir:{tmp_path / 'a'}", fps=None)
    assert [source.read().index for _ in range(7)] == list(range(7)) and source.read().colour is None
    with pytest.raises(FileNotFoundError, match="no depth PNGs"):
        DirectorySource(tmp_path)
    (tmp_path / "b" / "depth").mkdir(parents=True)
    cv2.imwrite(str(tmp_path / "b" / "depth" / "0.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="uint16"):
        DirectorySource(tmp_path / "b")


def test_dir_sink_round_trip_through_the_loop(tmp_path):
    write_recording(tmp_path / "rec", n=4)
    sink = DirectorySink(tmp_path / "out")
    source = DirectorySource(tmp_path / "rec", fps=None, loop=False)
    result = LiveLoop(source, content.CameraImage(), lambda depth, image: image[::-1].copy(), sink).run()
    written = sorted((tmp_path / "out").glob("frame_*.png"))
    assert len(written) == result.health["written"] >= 1
    last = cv2.cvtColor(cv2.imread(str(written[-1])), cv2.COLOR_BGR2RGB)
    rgb = cv2.cvtColor(
        cv2.imread(str(sorted((tmp_path / "rec" / "colour").glob("*.png"))[-1])), cv2.COLOR_BGR2RGB
    )
    np.testing.assert_array_equal(last, rgb[::-1])


def test_video_sink_and_video_source(tmp_path):
    path = tmp_path / "clip.avi"
    sink = VideoSink(path, fps=10)
    frames = [np.full((48, 64, 3), (40 * k, 100, 200 - 40 * k), np.uint8) for k in range(5)]
    for f in frames:
        sink.write(f)
    with pytest.raises(ValueError, match="differs"):
        sink.write(np.zeros((10, 10, 3), np.uint8))
    sink.close()
    source = VideoSource(str(path), camera_size=(32, 24), plane_depth_m=1.5)
    got = []
    with pytest.raises(SourceExhausted):
        while True:
            got.append(source.read())
    source.close()
    assert len(got) == 5 and got[0].colour.shape == (24, 32, 3)
    assert np.all(got[2].depth == np.float32(1.5))
    for frame, sent in zip(got, frames, strict=True):  # MJPG is lossy: compare the mean colour
        np.testing.assert_allclose(frame.colour.reshape(-1, 3).mean(0), sent[0, 0], atol=6)
    with pytest.raises(OSError, match="cannot open"):
        VideoSource(str(tmp_path / "missing.avi"))


def test_specs_are_checked():
    with pytest.raises(ValueError, match="expected sim"):
        open_source("kinect")
    with pytest.raises(ValueError, match="expected null"):
        open_sink("screen", (8, 8))
    with pytest.raises(ValueError, match="window:N"):
        open_sink("window:left", (8, 8))
    assert isinstance(open_sink("null", (8, 8)), NullSink)


def test_realsense_without_the_package_says_what_to_install():
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        with pytest.raises(MissingDependency, match=r"pip install 'diffprocam\[realsense\]'"):
            open_source("realsense")
    else:
        pytest.skip("pyrealsense2 is installed: the missing-package message cannot be checked")


def frame_of(depth, colour=None, index=0):
    return Frame(index, 0.0, depth.astype(np.float32), colour)


def test_strokes_are_drawn_where_they_were_drawn():
    strokes = content.Strokes()
    strokes.add([(5, 5), (30, 5)], colour=(255, 0, 0), thickness=1)
    image = strokes(frame_of(np.ones((20, 40)), np.zeros((20, 40, 3), np.uint8)))
    assert image.shape == (20, 40, 3) and image[5, 10, 0] > 200 and image[10, 10].sum() == 0
    strokes.clear()
    assert strokes(frame_of(np.ones((20, 40)))).sum() == 0


def test_spotlight_follows_the_nearest_object():
    spot = content.Spotlight(radius=4, label="ball")
    positions = []
    for k in range(6):
        depth = np.full((60, 80), 3.0)
        depth[20:32, 10 + 8 * k : 22 + 8 * k] = 2.0  # a box moving right in front of a wall
        depth[50:52, 70:72] = np.nan  # a hole is not an object
        image = spot(frame_of(depth, index=k))
        positions.append(spot.position)
        u, v = (int(round(c)) for c in spot.position)
        assert image[v, u].min() == 255 and image[5, 5].sum() == 0
    np.testing.assert_allclose(np.diff([p[0] for p in positions]), 8.0, atol=0.01)
    np.testing.assert_allclose([p[1] for p in positions], 25.5, atol=0.01)
    assert spot(frame_of(np.full((60, 80), 3.0))).sum() == 0 and spot.lost == 1


def test_the_blob_is_found_on_every_other_pixel_to_within_half_a_pixel():
    depth = np.full((61, 83), 3.0, np.float32)
    depth[21:36, 13:30] = 2.0  # odd edges: the samples miss a row and a column of it
    (u, v), box = content.nearest_blob(depth, step=1)
    assert (u, v) == (21.0, 28.0) and box == (13, 21, 17, 15)
    (u2, v2), box2 = content.nearest_blob(depth)  # step 2
    assert abs(u2 - u) <= 0.5 and abs(v2 - v) <= 0.5
    assert all(abs(a - b) <= 1 for a, b in zip(box2, box, strict=True))
    small = np.full((40, 40), 3.0, np.float32)
    small[10:16, 10:16] = 2.0  # 36 pixels: under min_area whatever the step
    assert content.nearest_blob(small) is None and content.nearest_blob(small, step=1) is None
    with pytest.raises(ValueError, match="step"):
        content.nearest_blob(depth, step=0)


def test_spotlight_with_the_opencv_tracker_starts_on_a_box():
    colour = np.zeros((60, 80, 3), np.uint8)
    colour[20:32, 10:22] = (200, 50, 50)
    spot = content.Spotlight(tracker="mil", radius=3, box=(10, 20, 12, 12))
    spot(frame_of(np.full((60, 80), 3.0), colour))
    assert spot.position == (16.0, 26.0)
    with pytest.raises(ValueError, match="needs a colour image"):
        content.Spotlight(tracker="mil")(frame_of(np.ones((8, 8))))


def test_segmentation_overlay_takes_masks_or_labels():
    def labels(image):
        out = np.zeros(image.shape[:2], np.int32)
        out[2:8, 2:8], out[10:16, 10:16] = 3, 7
        return out

    def masks(image):
        return np.stack([labels(image) == 3, labels(image) == 7])

    frame = frame_of(np.ones((20, 20)), np.zeros((20, 20, 3), np.uint8))
    a = content.SegmentationOverlay(labels, alpha=1.0, outline=False)(frame)
    b = content.SegmentationOverlay(masks, alpha=1.0, outline=False)(frame)
    np.testing.assert_array_equal(a, b)
    assert tuple(a[4, 4]) == tuple(content.PALETTE[0]) and tuple(a[12, 12]) == tuple(content.PALETTE[1])
    assert a[0, 0].sum() == 0
    seen = {}
    content.SegmentationOverlay(
        lambda img: seen.setdefault("shape", img.shape) and np.zeros((0, 20, 20), bool)
    )(frame_of(np.ones((20, 20))))
    assert seen["shape"] == (20, 20, 3)  # a depth-only frame gives the callable a grey image


def test_grid_camera_image_and_layers():
    frame = frame_of(np.full((64, 64), 2.0), np.full((64, 64, 3), 10, np.uint8))
    grid = content.Grid(spacing=16, thickness=1, colour=(0, 255, 0))(frame)
    assert grid[8, 3, 1] == 255 and grid[3, 8, 1] == 255 and grid[3, 3].sum() == 0
    both = content.Layers(content.Grid(spacing=16, thickness=1), content.CameraImage())(frame)
    assert both[3, 3, 0] == 10 and both[8, 3, 1] == 255
    assert content.CameraImage()(frame_of(np.full((4, 4), 2.0))).shape == (4, 4, 3)


def test_identification_pattern_shows_the_display_number():
    image = identification_pattern(320, 200, 1)
    assert image.shape == (200, 320, 3) and image.dtype == np.uint8
    assert np.all(image[0] == 255) and np.all(image[:, -1] == 255)
    assert (image[..., 2] == 0).any() and (image[..., 0] > 200).sum() > 500  # yellow digits
    assert not np.array_equal(image, identification_pattern(320, 200, 2))
