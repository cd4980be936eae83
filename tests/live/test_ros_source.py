"""`ros:/topic` images: hand decoding of sensor_msgs/Image, and a publisher that pauses."""

import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from miburi.errors import DataError
from miburi.live.sources import open_source
from miburi.live.stats import Stats
from miburi.ros.image import decode_image

RGB = (200, 10, 30)


def test_decode_encodings_and_padding():
    h, w = 3, 4
    rgb = np.zeros((h, w, 3), np.uint8) + np.array(RGB, np.uint8)
    padded = np.zeros((h, w * 3 + 4), np.uint8)  # 4 bytes of row padding
    padded[:, : w * 3] = rgb.reshape(h, -1)
    assert (decode_image("rgb8", h, w, w * 3 + 4, padded.tobytes()) == rgb).all()
    assert (decode_image("bgr8", h, w, w * 3, rgb[..., ::-1].tobytes()) == rgb).all()
    mono = decode_image("mono8", h, w, w, bytes(range(12)))
    assert mono.shape == (h, w, 3) and (mono[..., 0] == np.arange(12).reshape(h, w)).all()
    be = np.full((h, w), 0x1234, ">u2").tobytes()
    assert (decode_image("mono16", h, w, w * 2, be, is_bigendian=True) == 0x12).all()
    bgra = np.dstack([rgb[..., ::-1], np.full((h, w), 255, np.uint8)])
    assert (decode_image("bgra8", h, w, w * 4, bgra.tobytes()) == rgb).all()


def test_decode_rejects_bad_messages():
    with pytest.raises(DataError, match="yuv422"):
        decode_image("yuv422", 2, 2, 4, bytes(8))
    with pytest.raises(DataError, match="do not fit"):
        decode_image("rgb8", 4, 4, 12, bytes(20))


PUBLISHER = textwrap.dedent("""
    import time, rospy
    from sensor_msgs.msg import Image
    rospy.init_node("fake_camera", disable_signals=True)
    pub = rospy.Publisher("/cam/image_raw", Image, queue_size=2)
    def send(enc, data, step):
        pub.publish(Image(height=48, width=64, encoding=enc, step=step, data=data))
    rgb = bytes([200, 10, 30]) * (48 * 64)
    bgr = bytes([30, 10, 200]) * (48 * 64)
    for i in range(20):
        send("rgb8", rgb, 64 * 3); time.sleep(0.05)
    send("yuv422", bytes(48 * 64 * 2), 128)
    time.sleep(1.6)  # the camera driver hangs
    for i in range(80):
        send("bgr8" if i % 2 else "mono8", bgr if i % 2 else bytes([77]) * (48 * 64), 192 if i % 2 else 64)
        time.sleep(0.05)
""")


@pytest.mark.slow
def test_ros_image_topic_with_a_stall(ros_master):
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER], stderr=subprocess.DEVNULL)
    stats = Stats()
    stream = open_source("ros:/cam/image_raw", timeout=0.6, stats=stats)
    colours, t0 = [], time.monotonic()
    try:
        for f in stream:
            colours.append(tuple(int(c) for c in f.image[0, 0]))
            after = [c for c in colours if c != RGB]
            if len(after) >= 6 or time.monotonic() - t0 > 30:
                break
    finally:
        stream.close()
        pub.kill()
        pub.wait()
    assert RGB in colours and (77, 77, 77) in colours and colours.count(RGB) + len(after) == len(colours)
    assert stats.counts["source_reopens"] >= 1 and any("no frame for 0.6s" in e for e in stats.events)
    assert stats.counts["corrupt_frames"] >= 1 and any("yuv422" in e for e in stats.events)
