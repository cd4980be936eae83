"""The rospy side of `miburi.ros.ros1`: a throw-away process per master connection.

    python -m miburi.ros.ros1_child sub-image TOPIC [--node N]   -> framed raw images on stdout
    python -m miburi.ros.ros1_child sub-string TOPIC [--node N]  -> one line per message
    python -m miburi.ros.ros1_child pub-string TOPIC [--node N] [--latch] [--queue-size Q]
                                                                  <- one line per message on stdin

Image frames are sent undecoded (4-byte big-endian header length, JSON header, pixel bytes):
decoding by encoding happens in the parent (`miburi.ros.image`), without cv_bridge.
The process exits when its parent goes away (closed pipe).
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import threading
import time


def _init(node: str) -> None:
    import rospy

    rospy.init_node(node, anonymous=True, disable_signals=True, log_level=rospy.WARN)


def _sub_image(args) -> None:
    import rospy
    from sensor_msgs.msg import Image

    out, lock = sys.stdout.buffer, threading.Lock()

    def on_image(msg) -> None:
        head = json.dumps({"encoding": msg.encoding, "height": msg.height, "width": msg.width,
                           "step": msg.step, "is_bigendian": int(msg.is_bigendian),
                           "stamp": msg.header.stamp.to_sec(), "n": len(msg.data)}).encode()
        data = msg.data if isinstance(msg.data, bytes) else bytes(msg.data)
        try:
            with lock:
                out.write(struct.pack(">I", len(head)) + head)
                out.write(data)
                out.flush()
        except (BrokenPipeError, ValueError):
            os._exit(0)

    _init(args.node)
    rospy.Subscriber(args.topic, Image, on_image, queue_size=1, buff_size=2 ** 24)
    _wait_parent()


def _sub_string(args) -> None:
    import rospy
    from std_msgs.msg import String

    lock = threading.Lock()

    def on_string(msg) -> None:
        try:
            with lock:
                sys.stdout.write(msg.data.replace("\n", " ") + "\n")
                sys.stdout.flush()
        except (BrokenPipeError, ValueError):
            os._exit(0)

    _init(args.node)
    rospy.Subscriber(args.topic, String, on_string, queue_size=100)
    print("ready", flush=True)
    _wait_parent()


def _pub_string(args) -> None:
    import rosgraph
    import rospy
    from std_msgs.msg import String

    _init(args.node)
    pub = rospy.Publisher(args.topic, String, queue_size=args.queue_size, latch=args.latch)
    master = rosgraph.Master(rospy.get_name())
    print("ready", flush=True)
    published = False
    for seq, line in enumerate(sys.stdin):
        line = line.rstrip("\n")
        if not line:
            continue
        _await_subscribers(pub, master, args.topic, args.connect_wait)
        pub.publish(String(data=line))
        published = True
        print(f"sent {seq}", flush=True)
    if published:  # parent done: rospy sends from its own threads, so let them drain before exiting
        _await_subscribers(pub, master, args.topic, args.connect_wait)  # late subscribers get the latch
        time.sleep(LINGER)


LINGER = 0.5  # s a publisher stays up after its last message


def _await_subscribers(pub, master, topic: str, wait: float) -> None:
    """A fresh publisher has no connections yet: if the master knows subscribers, give them
    `wait` s to connect, so the first command after a (re)start is not lost."""
    if pub.get_num_connections() > 0 or wait <= 0:
        return
    try:
        _pubs, subs, _srvs = master.getSystemState()
    except Exception:  # noqa: BLE001 - master gone: publish anyway, nobody can hear it
        return
    wanted = next((len(nodes) for name, nodes in subs if name == topic), 0)
    deadline = time.monotonic() + wait
    while pub.get_num_connections() < wanted and time.monotonic() < deadline:
        time.sleep(0.02)


def _wait_parent() -> None:
    """Block until the parent closes our stdin (it exited or replaced us)."""
    sys.stdin.read()
    os._exit(0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="miburi.ros.ros1_child")
    p.add_argument("mode", choices=["sub-image", "sub-string", "pub-string"])
    p.add_argument("topic")
    p.add_argument("--node", default="miburi")
    p.add_argument("--latch", action="store_true")
    p.add_argument("--queue-size", type=int, default=10)
    p.add_argument("--connect-wait", type=float, default=1.0)
    args = p.parse_args(argv)
    {"sub-image": _sub_image, "sub-string": _sub_string, "pub-string": _pub_string}[args.mode](args)
    os._exit(0)  # rospy's threads would otherwise keep the process alive


if __name__ == "__main__":
    sys.exit(main())
