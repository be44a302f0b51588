"""sensor_msgs/Image <-> sensor_msgs/CompressedImage, byte-compatible with ROS 2 image_transport's plugins.

`compressed` (compressed_image_transport):
    format "<encoding>; jpeg compressed bgr8" (colour: OpenCV encodes B, G, R) or
    "<encoding>; jpeg compressed " (mono); "png" in place of "jpeg" for PNG. 8-bit colour / mono for
    JPEG, 8- or 16-bit for PNG. Older publishers write just "jpeg" / "png" (then colour is bgr8).
`compressedDepth` (compressed_depth_image_transport):
    format "<encoding>; compressedDepth png" (older: "<encoding>; compressedDepth"); data = the
    12-byte ConfigHeader {int32 format = INV_DEPTH (0), float32 depthParam[2]} (little-endian, as the
    C++ plugin memcpy's it on x86 / ARM) + a 16-bit PNG.
    - 16UC1 / mono16 (millimetres): values above depth_max (m) become 0, then lossless PNG; the header's
      params are 0.
    - 32FC1 (metres): inverse-depth quantisation q = uint16(A / d + B) (truncated, as C++ converts float to
      unsigned short) with A = z0 (z0 + 1), B = 1 - A / depth_max, z0 = depth_quantization (ROS default
      100); d >= depth_max, NaN, inf and d <= 0 give q = 0. Decoding: d = A / (q - B), q = 0 -> NaN.
      The error is one quantisation step, 0 <= d' - d < d'^2 / A (1 cm at 10 m for z0 = 100); depths below
      A / 65535 (0.15 m) saturate there. The header carries A and B.
    ROS 2 defaults: depth_max 10 m, depth_quantization 100, png_level 9. RVL ("compressedDepth rvl") is
    not supported here and is refused in one sentence, as any other unknown format.

Every failure (unknown encoding or format string, a payload that does not decode, an image whose size or
channels contradict its encoding) raises `CodecError`, one sentence. cv2 is imported on first use.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import msg_class

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
#: compressed_depth_image_transport's ConfigHeader: enum compressionFormat (int), float depthParam[2]
DEPTH_HEADER = struct.Struct("<iff")
INV_DEPTH = 0
#: ROS 2 compressed_depth_image_transport publisher defaults
ROS_DEPTH_MAX_M, ROS_DEPTH_QUANTIZATION, ROS_DEPTH_PNG_LEVEL = 10.0, 100.0, 9

_COLOUR = {"rgb8": 3, "bgr8": 3, "mono8": 1}
_SIXTEEN = ("16UC1", "mono16")
_DEPTH = (*_SIXTEEN, "32FC1")


class CodecError(MapgError):
    """An image that cannot be compressed, or a CompressedImage that cannot be decompressed."""


def _cv2():
    import cv2

    return cv2


def _pixels(msg: Any) -> np.ndarray:
    """The image's pixels as the encoding says (rgb8 stays R, G, B; bgr8 stays B, G, R), checked."""
    from mapg_robot.msgs.sensors import image_to_numpy

    try:
        img = image_to_numpy(msg)  # colour comes back as R, G, B
    except MapgError as exc:
        raise CodecError(str(exc)) from None
    if msg.encoding == "bgr8":
        img = img[:, :, ::-1]
    if img.size == 0:
        raise CodecError(f"the {msg.encoding} image is empty ({msg.width} x {msg.height})")
    return np.ascontiguousarray(img)


def _image(header: Any, pixels: np.ndarray, encoding: str) -> Any:
    """A sensor_msgs/Image with `header` (kept as received) from pixels in the encoding's own order."""
    px = np.ascontiguousarray(pixels)
    h, w = px.shape[:2]
    return msg_class(IMAGE)(header=header, height=h, width=w, encoding=encoding, is_bigendian=0,
                            step=w * (px.shape[2] if px.ndim == 3 else 1) * px.dtype.itemsize,
                            data=np.frombuffer(px.tobytes(), dtype=np.uint8))


def _compressed(header: Any, fmt: str, data: bytes) -> Any:
    return msg_class(COMPRESSED_IMAGE)(header=header, format=fmt, data=np.frombuffer(data, dtype=np.uint8))


def _imencode(ext: str, img: np.ndarray, params: list[int], what: str) -> bytes:
    cv2 = _cv2()
    try:
        ok, buf = cv2.imencode(ext, img, params)
    except cv2.error as exc:
        raise CodecError(f"OpenCV could not encode the {what} as {ext[1:].upper()}: {str(exc).strip()}") from None
    if not ok:
        raise CodecError(f"OpenCV could not encode the {what} as {ext[1:].upper()}")
    return buf.tobytes()


def _imdecode(data: Any, what: str) -> np.ndarray:
    cv2 = _cv2()
    buf = np.asarray(data, dtype=np.uint8).reshape(-1)
    if buf.size == 0:
        raise CodecError(f"the {what} payload is empty")
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        raise CodecError(f"the {what} payload of {buf.size} bytes does not decode (corrupt or truncated)")
    return img


# ---------------------------------------------------------------- compressed (JPEG / PNG)


def compress_image(msg: Any, fmt: str = "jpeg", jpeg_quality: int = 80, png_level: int = 3,
                   jpeg_chroma: str = "420") -> Any:
    """CompressedImage of a rgb8 / bgr8 / mono8 (JPEG or PNG) or 16UC1 / mono16 (PNG) Image, as
    compressed_image_transport writes it (`fmt` "jpeg" | "png"). `jpeg_chroma` "420" (libjpeg's and
    image_transport's chroma subsampling) or "444" (full-resolution colour: any JPEG decoder reads it)."""
    if fmt not in ("jpeg", "png"):
        raise CodecError(f"unknown compressed format '{fmt}' (use jpeg or png)")
    if jpeg_chroma not in ("420", "444"):
        raise CodecError(f"unknown JPEG chroma sampling '{jpeg_chroma}' (use 420 or 444)")
    enc = msg.encoding
    if enc not in _COLOUR and not (fmt == "png" and enc in _SIXTEEN):
        allowed = "rgb8, bgr8, mono8" + (", 16UC1, mono16" if fmt == "png" else "")
        raise CodecError(f"{fmt.upper()} compression takes {allowed} images, not '{enc}'")
    img = _pixels(msg)
    colour = img.ndim == 3
    if colour and enc == "rgb8":
        img = np.ascontiguousarray(img[:, :, ::-1])  # OpenCV writes B, G, R
    target = "bgr8" if colour else ""
    if fmt == "jpeg":
        cv2 = _cv2()
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        if jpeg_chroma == "444" and colour:
            params += [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
        data = _imencode(".jpg", img, params, f"{enc} image")
    else:
        data = _imencode(".png", img, [_cv2().IMWRITE_PNG_COMPRESSION, int(png_level)], f"{enc} image")
    return _compressed(msg.header, f"{enc}; {fmt} compressed {target}", data)


def parse_compressed_format(fmt: str) -> tuple[str | None, str, bool]:
    """(encoding or None for the old bare form, "jpeg" | "png", whether colour was written as B, G, R)."""
    enc, sep, rest = fmt.partition(";")
    if not sep:  # the old form: just the codec name
        codec = fmt.strip().lower()
        if codec in ("jpeg", "jpg", "png"):
            return None, "png" if codec == "png" else "jpeg", True
        raise CodecError(f"unknown CompressedImage format '{fmt}' (expected e.g. 'rgb8; jpeg compressed bgr8')")
    rest = rest.strip()
    for codec in ("jpeg", "png"):
        if rest.startswith(f"{codec} compressed"):
            return enc.strip(), codec, "compressed bgr" in rest
    raise CodecError(f"unknown CompressedImage format '{fmt}' (expected '<encoding>; jpeg compressed ...' or "
                     "'<encoding>; png compressed ...')")


def decompress_image(msg: Any) -> Any:
    """The Image a `compressed` CompressedImage holds, in the encoding its format names (header kept)."""
    enc, codec, bgr = parse_compressed_format(msg.format)
    img = _imdecode(msg.data, f"{codec.upper()} image")
    channels = img.shape[2] if img.ndim == 3 else 1
    if enc is None:
        enc = "bgr8" if channels == 3 else "mono8" if img.dtype == np.uint8 else "mono16"
    if enc in _COLOUR:
        want_ch, want_dt = _COLOUR[enc], np.uint8
    elif enc in _SIXTEEN:
        want_ch, want_dt = 1, np.uint16
    else:
        raise CodecError(f"CompressedImage format '{msg.format}' names encoding '{enc}', which this decoder "
                         "does not produce (rgb8, bgr8, mono8, 16UC1, mono16)")
    if channels != want_ch or img.dtype != want_dt:
        raise CodecError(f"the {codec.upper()} payload holds {channels}-channel {img.dtype} pixels, not {enc}")
    if channels == 3 and (enc == "rgb8") == bgr:  # stored B, G, R but wanted R, G, B (or the other way)
        img = img[:, :, ::-1]
    return _image(msg.header, img, enc)


# ---------------------------------------------------------------- compressedDepth


def depth_quantisation(depth_max_m: float, depth_quantization: float) -> tuple[float, float]:
    """compressed_depth_image_transport's (A, B) as float32: A = z0 (z0 + 1), B = 1 - A / depth_max."""
    z0, dmax = np.float32(depth_quantization), np.float32(depth_max_m)
    a = np.float32(z0 * (z0 + np.float32(1.0)))
    return float(a), float(np.float32(np.float32(1.0) - a / dmax))


def compress_depth(msg: Any, depth_max_m: float = ROS_DEPTH_MAX_M, depth_quantization: float = ROS_DEPTH_QUANTIZATION,
                   png_level: int = ROS_DEPTH_PNG_LEVEL) -> Any:
    """`compressedDepth` CompressedImage of a 16UC1 / mono16 (mm) or 32FC1 (m) depth Image (see the module)."""
    if msg.encoding not in _DEPTH:
        raise CodecError(f"compressedDepth takes 16UC1, mono16 or 32FC1 depth images, not '{msg.encoding}'")
    if not depth_max_m > 0:
        raise CodecError(f"compressedDepth needs a positive depth_max (got {depth_max_m})")
    depth = _pixels(msg)
    if msg.encoding == "32FC1":
        a, b = depth_quantisation(depth_max_m, depth_quantization)
        d = depth.astype(np.float32)
        valid = np.isfinite(d) & (d > 0) & (d < np.float32(depth_max_m))
        q = np.zeros(d.shape, dtype=np.uint16)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            inv = np.float32(a) / d[valid] + np.float32(b)
        q[valid] = np.clip(np.floor(inv), 1, 65535).astype(np.uint16)  # truncation, as C++ float -> ushort
        header = DEPTH_HEADER.pack(INV_DEPTH, a, b)
    else:
        q = depth.astype(np.uint16, copy=True)
        q[q > min(65535, int(depth_max_m * 1000.0))] = 0
        header = DEPTH_HEADER.pack(INV_DEPTH, 0.0, 0.0)
    png = _imencode(".png", q, [_cv2().IMWRITE_PNG_COMPRESSION, int(png_level)], f"{msg.encoding} depth image")
    return _compressed(msg.header, f"{msg.encoding}; compressedDepth png", header + png)


def parse_depth_format(fmt: str) -> str:
    """The depth encoding a `compressedDepth` format string names (only its PNG variant is decoded)."""
    enc, sep, rest = fmt.partition(";")
    enc, rest = enc.strip(), rest.strip()
    if sep and rest not in ("compressedDepth", "compressedDepth png"):
        raise CodecError(f"unsupported compressedDepth format '{fmt}' (this decoder reads "
                         "'<encoding>; compressedDepth png' only)")
    if enc not in _DEPTH:
        raise CodecError(f"compressedDepth format '{fmt}' names encoding '{enc}', not 16UC1, mono16 or 32FC1")
    return enc


def decompress_depth(msg: Any) -> Any:
    """The depth Image a `compressedDepth` CompressedImage holds (16UC1 / mono16 exact; 32FC1 within a step)."""
    enc = parse_depth_format(msg.format)
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if data.size <= DEPTH_HEADER.size:
        raise CodecError(f"the compressedDepth payload has {data.size} bytes, no more than its "
                         f"{DEPTH_HEADER.size}-byte header")
    _fmt, a, b = DEPTH_HEADER.unpack(data[: DEPTH_HEADER.size].tobytes())
    q = _imdecode(data[DEPTH_HEADER.size:], "compressedDepth PNG")
    if q.ndim != 2 or q.dtype != np.uint16:
        raise CodecError(f"the compressedDepth PNG holds {q.dtype} pixels in {q.shape[2] if q.ndim == 3 else 1} "
                         "channels, not 16-bit single-channel")
    if enc != "32FC1":
        return _image(msg.header, q, enc)
    if not (np.isfinite(a) and np.isfinite(b) and a > 0):
        raise CodecError(f"the compressedDepth header's quantisation parameters ({a:g}, {b:g}) are not usable")
    d = np.full(q.shape, np.nan, dtype=np.float32)
    nz = q != 0
    with np.errstate(divide="ignore", invalid="ignore"):
        d[nz] = np.float32(a) / (q[nz].astype(np.float32) - np.float32(b))
    return _image(msg.header, d, "32FC1")


# ---------------------------------------------------------------- plain PNG of depth (the `compressed` transport)


def compress_depth_png(msg: Any, png_level: int = 3) -> Any:
    """A depth image through the `compressed` transport as PNG: 16UC1 / mono16 as it is (lossless); 32FC1
    metres as 16UC1 millimetres (rounded, NaN / <= 0 / above 65.535 m -> 0), so it decodes as 16UC1."""
    if msg.encoding in _SIXTEEN:
        return compress_image(msg, "png", png_level=png_level)
    if msg.encoding != "32FC1":
        raise CodecError(f"PNG depth takes 16UC1, mono16 or 32FC1 images, not '{msg.encoding}'")
    d = _pixels(msg).astype(np.float64) * 1000.0
    ok = np.isfinite(d) & (d > 0) & (d <= 65535)
    mm = np.zeros(d.shape, dtype=np.uint16)
    mm[ok] = np.rint(d[ok]).astype(np.uint16)
    data = _imencode(".png", mm, [_cv2().IMWRITE_PNG_COMPRESSION, int(png_level)], "32FC1 depth image")
    return _compressed(msg.header, "16UC1; png compressed ", data)
