"""ROS bag source: bags written with ``rosbags`` (ROS 1, ROS 2 sqlite3 and MCAP) play back as RGB-D frames."""

import numpy as np
import pytest

from runtime import LiveLoop, SourceExhausted
from runtime.sinks import NullSink
from runtime.sources import BagSource, open_source

rosbags = pytest.importorskip("rosbags", reason="rosbags (the [ros] extra) is not installed")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

H, W = 6, 8


def image_msg(types, pixels, encoding, stamp_ns, bigendian=False):
    Image, Header, Time = (
        types.types[n]
        for n in ("sensor_msgs/msg/Image", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    data = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<")).tobytes()
    step = W * channels * pixels.dtype.itemsize
    time = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header = (
        Header(stamp=time, frame_id="camera")
        if "seq" not in Header.__dataclass_fields__
        else Header(seq=0, stamp=time, frame_id="camera")
    )
    return Image(header=header, height=H, width=W, encoding=encoding, is_bigendian=int(bigendian), step=step,
                 data=np.frombuffer(data, np.uint8))  # fmt: skip


def sequence(n=4):
    rng = np.random.default_rng(1)
    depth = [rng.integers(1, 5000, (H, W)).astype(np.uint16) for _ in range(n)]
    colour = [rng.integers(0, 256, (H, W, 3)).astype(np.uint8) for _ in range(n)]
    return depth, colour


def write_bag(
    path, version, depth, colour, depth_encoding="16UC1", colour_encoding="bgr8", storage="sqlite3"
):
    if version == 1:
        from rosbags.rosbag1 import Writer

        types = get_typestore(Stores.ROS1_NOETIC)
        writer, serialize = Writer(path), types.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        types = get_typestore(Stores.ROS2_HUMBLE)
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), types.serialize_cdr
    with writer:
        msgtype = "sensor_msgs/msg/Image"
        c_depth = writer.add_connection("/camera/depth/image_raw", msgtype, typestore=types)
        c_colour = writer.add_connection("/camera/color/image_raw", msgtype, typestore=types)
        for k, (d, c) in enumerate(zip(depth, colour, strict=True)):
            t = 10**9 + k * 33_000_000
            pixels = c[..., ::-1] if colour_encoding == "bgr8" else c
            writer.write(c_colour, t, serialize(image_msg(types, pixels, colour_encoding, t), msgtype))
            dpix = d.astype(np.float32) * 0.001 if depth_encoding == "32FC1" else d
            writer.write(
                c_depth, t + 1000, serialize(image_msg(types, dpix, depth_encoding, t + 1000), msgtype)
            )


@pytest.mark.parametrize(
    "version, storage, depth_encoding",
    [(1, None, "16UC1"), (2, "sqlite3", "16UC1"), (2, "mcap", "32FC1")],
)
def test_bag_frames_equal_what_was_recorded(tmp_path, version, storage, depth_encoding):
    depth, colour = sequence()
    path = tmp_path / ("rec.bag" if version == 1 else "rec")
    write_bag(path, version, depth, colour, depth_encoding=depth_encoding, storage=storage)
    source = BagSource(path, fps=None, loop=False)
    assert (source.depth_topic, source.colour_topic) == ("/camera/depth/image_raw", "/camera/color/image_raw")
    assert source.camera_size == (W, H) and source.frames == 4
    for k in range(4):
        frame = source.read()
        assert frame.index == k and frame.depth.dtype == np.float32
        np.testing.assert_allclose(frame.depth, depth[k] * np.float32(0.001), rtol=1e-6)
        np.testing.assert_array_equal(frame.colour, colour[k])
    with pytest.raises(SourceExhausted):
        source.read()
    source.close()


def test_bag_source_loops_through_the_live_loop(tmp_path):
    depth, colour = sequence(3)
    write_bag(tmp_path / "rec.bag", 1, depth, colour, colour_encoding="rgb8")
    source = open_source(f"bag:{tmp_path / 'rec.bag'}", fps=100.0)
    result = LiveLoop(source, lambda f: f.colour, lambda d, image: image, NullSink()).run(frames=8)
    source.close()
    assert result.frames == 8 and result.health["missing"] == 0 and result.errors == 0


def test_bag_without_a_depth_topic_is_refused(tmp_path):
    depth, colour = sequence(1)
    write_bag(tmp_path / "rec.bag", 1, depth, colour)
    with pytest.raises(ValueError, match="no depth image topic '/nope'"):
        BagSource(tmp_path / "rec.bag", depth_topic="/nope")
    with pytest.raises(FileNotFoundError):
        BagSource(tmp_path / "missing.bag")


def test_the_per_frame_commands_play_a_bag_once_at_the_cameras_size(tmp_path):
    from diffprocam.cli import CommandError
    from diffprocam.cli.depth_frames import depth_frames

    depth, colour = sequence(3)
    write_bag(tmp_path / "rec.bag", 1, depth, colour)
    frames = list(depth_frames(f"bag:{tmp_path / 'rec.bag'}", 0.001, (W, H)))
    assert [index for index, _, _ in frames] == [0, 1, 2]
    assert np.all(np.diff([t for _, t, _ in frames]) >= 0)
    for (_, _, got), want in zip(frames, depth, strict=True):
        np.testing.assert_allclose(got, want * np.float32(0.001), rtol=1e-6)
    with pytest.raises(CommandError, match=f"--source bag:.*depth is {W}x{H}, the camera is 640x480"):
        depth_frames(f"bag:{tmp_path / 'rec.bag'}", 0.001, (640, 480))
