#!/usr/bin/env python3
"""Independent reference for crates/rosbag's ROS 1 reader (stdlib only).

Written against the ROS wiki's "Bags/Format/2.0" description, without the
Rust code: walks the records of a ROS 1 bag (chunks uncompressed or bz2),
decodes geometry_msgs/PoseStamped by hand with `struct`, and prints per
topic the message count, the first, middle and last pose (header stamp, x y z
qx qy qz qw) and the sums of x, y, z over all messages in bag order. The
numbers in crates/rosbag/tests/real_bags.rs were produced by

    python3 tools/rosbag/ros1_reference.py ../shared/data/ros/ROS_example.bag
"""
import bz2
import struct
import sys


def fields(buf):
    out, i = {}, 0
    while i < len(buf):
        (n,) = struct.unpack_from("<I", buf, i)
        i += 4
        k, v = buf[i : i + n].split(b"=", 1)
        out[k.decode()] = v
        i += n
    return out


def records(buf, i, end):
    while i < end:
        (hl,) = struct.unpack_from("<I", buf, i)
        h = fields(buf[i + 4 : i + 4 + hl])
        i += 4 + hl
        (dl,) = struct.unpack_from("<I", buf, i)
        d = buf[i + 4 : i + 4 + dl]
        i += 4 + dl
        yield h, d


def pose_stamped(d):
    seq, sec, nsec, flen = struct.unpack_from("<IIII", d, 0)
    o = 16 + flen
    vals = struct.unpack_from("<7d", d, o)
    return (sec, nsec) + vals


def main(path):
    buf = open(path, "rb").read()
    assert buf.startswith(b"#ROSBAG V2.0\n")
    conns, msgs, comp = {}, {}, {}
    for h, d in records(buf, 13, len(buf)):
        op = h["op"][0]
        if op == 5:
            c = h["compression"].decode()
            comp[c] = comp.get(c, 0) + 1
            if c == "bz2":
                d = bz2.decompress(d)
            elif c != "none":
                raise SystemExit("compression " + c + " not handled here")
            for h2, d2 in records(d, 0, len(d)):
                op2 = h2["op"][0]
                if op2 == 7:
                    cid = struct.unpack("<I", h2["conn"])[0]
                    conns[cid] = fields(d2)["type"].decode(), h2["topic"].decode()
                elif op2 == 2:
                    cid = struct.unpack("<I", h2["conn"])[0]
                    msgs.setdefault(cid, []).append(pose_stamped(d2))
    print("chunks by compression:", comp)
    for cid, (typ, topic) in sorted(conns.items()):
        m = msgs.get(cid, [])
        print(topic, typ, len(m))
        for k in (0, len(m) // 2, len(m) - 1):
            s = m[k]
            print("  [%d] %d.%09d %s" % (k, s[0], s[1], " ".join(repr(v) for v in s[2:])))
        sx = sy = sz = 0.0
        for s in m:
            sx += s[2]
            sy += s[3]
            sz += s[4]
        print("  sums", repr(sx), repr(sy), repr(sz))


main(sys.argv[1])
