"""Known-answer tests of the link's codecs (mapg_robot/transport/codecs.py) against image_transport's formats."""

from __future__ import annotations

import struct

import numpy as np
import pytest

T_NS = 1_700_000_000_123_456_789
FRAME = "zed_left_camera_optical_frame"


def _image(arr, enc):
    from mapg_robot.msgs.sensors import image_msg

    return image_msg(arr, T_NS, FRAME, enc)


def _pixels(msg):
    from mapg_robot.msgs.sensors import image_to_numpy

    return image_to_numpy(msg)


def _smooth_rgb(h=90, w=160):
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([(x * 255 // w), (y * 255 // h), np.full_like(x, 90)], axis=2).astype(np.uint8)


def test_16uc1_compressed_depth_is_lossless_with_ros_header_and_format():
    from mapg_robot.transport.codecs import compress_depth, decompress_depth

    rng = np.random.default_rng(3)
    mm = rng.integers(0, 9000, size=(90, 160)).astype(np.uint16)
    mm[:5] = 0  # no return stays 0
    mm[10, 10] = 12_000  # beyond depth_max 10 m: sent as no return, as compressed_depth_image_transport does
    c = compress_depth(_image(mm, "16UC1"), depth_max_m=10.0)
    assert c.format == "16UC1; compressedDepth png"
    data = bytes(np.asarray(c.data, dtype=np.uint8))
    assert data[:12] == struct.pack("<iff", 0, 0.0, 0.0) == bytes(12)  # ConfigHeader{format INV_DEPTH, 0, 0}
    assert data[12:20] == b"\x89PNG\r\n\x1a\n"
    back = decompress_depth(c)
    assert back.encoding == "16UC1" and (back.height, back.width) == (90, 160)
    assert back.header.stamp.sec == T_NS // 10**9 and back.header.stamp.nanosec == T_NS % 10**9
    assert back.header.frame_id == FRAME
    want = mm.copy()
    want[10, 10] = 0
    np.testing.assert_array_equal(_pixels(back), want)


def test_32fc1_known_answers_and_round_trip_within_one_quantisation_step():
    from mapg_robot.transport.codecs import compress_depth, decompress_depth, depth_quantisation

    a, b = depth_quantisation(10.0, 100.0)
    assert (a, b) == (10100.0, -1009.0)  # A = z0 (z0 + 1), B = 1 - A / depth_max
    d = np.array([[1.0, 2.5, np.nan, 0.0, 10.0, 12.0, np.inf, -1.0]], dtype=np.float32)
    c = compress_depth(_image(d, "32FC1"), depth_max_m=10.0, depth_quantization=100.0)
    assert c.format == "32FC1; compressedDepth png"
    data = bytes(np.asarray(c.data, dtype=np.uint8))
    assert data[:12] == struct.pack("<iff", 0, 10100.0, -1009.0)
    import cv2

    q = cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED)
    # q = uint16(A / d + B): 1 m -> 9091, 2.5 m -> 3031; NaN, 0, >= depth_max, inf, negative -> 0
    assert q.dtype == np.uint16 and q.tolist() == [[9091, 3031, 0, 0, 0, 0, 0, 0]]
    back = _pixels(decompress_depth(c))
    assert back[0, 0] == 1.0 and back[0, 1] == 2.5
    assert np.isnan(back[0, 2:]).all()

    rng = np.random.default_rng(7)
    depth = rng.uniform(0.2, 9.99, size=(90, 160)).astype(np.float32)
    got = _pixels(decompress_depth(compress_depth(_image(depth, "32FC1"), 10.0, 100.0)))
    err = got.astype(np.float64) - depth
    bound = got.astype(np.float64) ** 2 / a  # one inverse-depth step (truncation: never nearer)
    assert np.all(err >= -1e-5) and np.all(err <= bound * 1.001 + 1e-5)
    assert float(np.abs(err).max()) < 0.01  # < 1 cm up to 10 m at z0 = 100


def test_a_payload_written_as_the_cpp_plugin_lays_it_out_decodes():
    """Header + PNG built by hand (struct + OpenCV), as compressed_depth_image_transport memcpy's them."""
    import cv2

    from mapg_robot.msgs.geometry import header
    from mapg_robot.msgs.typestore import msg_class
    from mapg_robot.transport.codecs import decompress_depth

    q = np.array([[9091, 0], [3031, 1]], dtype=np.uint16)
    png = cv2.imencode(".png", q)[1].tobytes()
    for fmt in ("32FC1; compressedDepth png", "32FC1; compressedDepth"):  # Jazzy's and the older format string
        msg = msg_class("sensor_msgs/msg/CompressedImage")(
            header=header(T_NS, FRAME), format=fmt,
            data=np.frombuffer(struct.pack("<iff", 0, 10100.0, -1009.0) + png, np.uint8))
        d = _pixels(decompress_depth(msg))
        assert d[0, 0] == 1.0 and d[1, 0] == 2.5 and np.isnan(d[0, 1])
        assert d[1, 1] == pytest.approx(10100.0 / 1010.0)


def test_jpeg_colour_round_trip_keeps_channel_order_and_format_strings():
    from mapg_robot.transport.codecs import compress_image, decompress_image

    rgb = _smooth_rgb()
    for enc, given in (("rgb8", rgb), ("bgr8", rgb[:, :, ::-1])):
        c = compress_image(_image(given, enc), "jpeg", 90)
        assert c.format == f"{enc}; jpeg compressed bgr8"
        assert bytes(np.asarray(c.data[:2], dtype=np.uint8)) == b"\xff\xd8"  # a JPEG stream
        back = decompress_image(c)
        assert back.encoding == enc and back.header.frame_id == FRAME
        err = np.abs(_pixels(back).astype(int) - rgb.astype(int))  # image_to_numpy returns R, G, B for both
        assert err.mean() < 2.0 and err.max() < 40
    red = np.zeros((16, 16, 3), np.uint8)
    red[..., 0] = 255
    px = _pixels(decompress_image(compress_image(_image(red, "rgb8"))))
    assert px[..., 0].min() > 240 and px[..., 2].max() < 15  # red stays red, not blue
    mono = compress_image(_image(rgb[:, :, 1].copy(), "mono8"))
    assert mono.format == "mono8; jpeg compressed "
    assert decompress_image(mono).encoding == "mono8"


def test_png_colour_and_16bit_are_lossless_and_the_bare_old_format_reads_as_bgr8():
    from mapg_robot.transport.codecs import compress_depth_png, compress_image, decompress_image

    rgb = _smooth_rgb()
    c = compress_image(_image(rgb, "rgb8"), "png")
    assert c.format == "rgb8; png compressed bgr8"
    np.testing.assert_array_equal(_pixels(decompress_image(c)), rgb)
    mm = (np.arange(90 * 160, dtype=np.uint16) * 3).reshape(90, 160)
    p = compress_depth_png(_image(mm, "16UC1"))
    assert p.format == "16UC1; png compressed "
    np.testing.assert_array_equal(_pixels(decompress_image(p)), mm)
    metres = np.array([[1.2344, np.nan]], np.float32)
    p32 = decompress_image(compress_depth_png(_image(metres, "32FC1")))
    assert p32.encoding == "16UC1" and _pixels(p32).tolist() == [[1234, 0]]
    c.format = "jpeg"  # what image_transport before the '<encoding>; ...' form wrote (PNG data: decoded by content)
    old = decompress_image(c)
    assert old.encoding == "bgr8"
    np.testing.assert_array_equal(_pixels(old), rgb)  # image_to_numpy turns bgr8 back into R, G, B


@pytest.mark.parametrize("fmt, payload, match", [
    ("rgb8; jpeg compressed bgr8", b"\xff\xd8\xff\xe0 not a jpeg at all", "does not decode"),
    ("rgb8; jpeg compressed bgr8", b"", "empty"),
    ("rgb8; h264 compressed bgr8", b"\xff\xd8", "unknown CompressedImage format"),
    ("theora", b"\x00", "unknown CompressedImage format"),
    ("yuv422; jpeg compressed bgr8", None, "does not produce"),
])
def test_bad_compressed_images_are_one_sentence(fmt, payload, match):
    from mapg_robot.msgs.geometry import header
    from mapg_robot.msgs.typestore import msg_class
    from mapg_robot.transport.codecs import CodecError, compress_image, decompress_image

    if payload is None:
        payload = bytes(np.asarray(compress_image(_image(_smooth_rgb(), "rgb8")).data, np.uint8))
    msg = msg_class("sensor_msgs/msg/CompressedImage")(header=header(T_NS, FRAME), format=fmt,
                                                        data=np.frombuffer(payload, np.uint8))
    with pytest.raises(CodecError, match=match) as info:
        decompress_image(msg)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("fmt, payload, match", [
    ("32FC1; compressedDepth rvl", bytes(12) + b"\x01\x02", "unsupported compressedDepth format"),
    ("32FC1; compressedDepth png", bytes(12), "no more than its 12-byte header"),
    ("32FC1; compressedDepth png", bytes(12) + b"\x89PNG broken", "does not decode"),
    ("rgb8; compressedDepth png", bytes(12) + b"\x89PNG", "not 16UC1, mono16 or 32FC1"),
])
def test_bad_compressed_depth_is_one_sentence(fmt, payload, match):
    from mapg_robot.msgs.geometry import header
    from mapg_robot.msgs.typestore import msg_class
    from mapg_robot.transport.codecs import CodecError, decompress_depth

    msg = msg_class("sensor_msgs/msg/CompressedImage")(header=header(T_NS, FRAME), format=fmt,
                                                        data=np.frombuffer(payload, np.uint8))
    with pytest.raises(CodecError, match=match):
        decompress_depth(msg)


def test_encodings_a_codec_does_not_take_are_refused():
    from mapg_robot.transport.codecs import CodecError, compress_depth, compress_image

    with pytest.raises(CodecError, match="not '32FC1'"):
        compress_image(_image(np.ones((4, 4), np.float32), "32FC1"))
    with pytest.raises(CodecError, match="not 'rgb8'"):
        compress_depth(_image(_smooth_rgb(4, 4), "rgb8"))


def test_444_jpeg_keeps_colour_at_full_resolution_under_the_same_format_string():
    from mapg_robot.transport.codecs import compress_image, decompress_image

    tiles = np.zeros((32, 32, 3), np.uint8)  # 2-pixel red / green stripes: what 4:2:0 chroma averages away
    tiles[:, 0::4, 0] = tiles[:, 1::4, 0] = 220
    tiles[:, 2::4, 1] = tiles[:, 3::4, 1] = 220
    errs = {}
    for chroma in ("420", "444"):
        c = compress_image(_image(tiles, "rgb8"), "jpeg", 90, jpeg_chroma=chroma)
        assert c.format == "rgb8; jpeg compressed bgr8"
        errs[chroma] = np.abs(_pixels(decompress_image(c)).astype(int) - tiles).mean()
    assert errs["444"] < errs["420"] / 2, errs


def test_damaged_payloads_decode_or_raise_codec_error_only():
    """Truncations and bit flips of valid payloads: an Image (libjpeg reads a cut JPEG as far as it goes) or
    CodecError, never another exception."""
    from mapg_robot.transport.codecs import (CodecError, compress_depth, compress_image, decompress_depth,
                                             decompress_image)

    rng = np.random.default_rng(11)
    good = [(compress_image(_image(_smooth_rgb(), "rgb8")), decompress_image),
            (compress_image(_image(_smooth_rgb(), "rgb8"), "png"), decompress_image),
            (compress_depth(_image(rng.uniform(0.3, 9, (90, 160)).astype(np.float32), "32FC1")), decompress_depth),
            (compress_depth(_image(rng.integers(0, 9000, (90, 160)).astype(np.uint16), "16UC1")), decompress_depth)]
    outcomes = {"image": 0, "refused": 0}
    for msg, decode in good:
        data = bytes(np.asarray(msg.data, np.uint8))
        for _ in range(40):
            cut = bytearray(data[: int(rng.integers(0, len(data)))])
            for _flip in range(int(rng.integers(0, 4))):
                if cut:
                    cut[int(rng.integers(0, len(cut)))] ^= 0xFF
            msg.data = np.frombuffer(bytes(cut), np.uint8)
            try:
                decode(msg)
                outcomes["image"] += 1
            except CodecError:
                outcomes["refused"] += 1
    assert outcomes["refused"] > 0 and sum(outcomes.values()) == 160
