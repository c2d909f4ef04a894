#!/usr/bin/env python3
"""Independent reference for crates/rosbag's ROS 2 sqlite reader and TF chains.

Stdlib only (sqlite3, struct), written from the rosbag2 sqlite schema (tables
`topics`, `messages`) and the OMG CDR rules (4-byte encapsulation header,
primitives aligned to their size from the end of that header, strings as a
u32 length counting the NUL), without the Rust code. Decodes every
tf2_msgs/msg/TFMessage, prints the links, and composes odom -> base_link =
T(odom, base_footprint)(t) * T(base_footprint, base_link)(static) by hand
with Hamilton quaternions, at every stamp of the dynamic link. The numbers in
crates/rosbag/tests/real_bags.rs were produced by

    python3 tools/rosbag/ros2_tf_reference.py ../shared/data/ros/tf_example/tf_example.db3
"""
import sqlite3
import struct
import sys


class Cdr:
    def __init__(self, b):
        assert b[1] == 1, "little-endian CDR expected"
        self.b, self.o = b, 4

    def al(self, n):
        r = (self.o - 4) % n
        if r:
            self.o += n - r

    def u32(self):
        self.al(4)
        (v,) = struct.unpack_from("<I", self.b, self.o)
        self.o += 4
        return v

    def i32(self):
        self.al(4)
        (v,) = struct.unpack_from("<i", self.b, self.o)
        self.o += 4
        return v

    def f64(self):
        self.al(8)
        (v,) = struct.unpack_from("<d", self.b, self.o)
        self.o += 8
        return v

    def s(self):
        n = self.u32()
        v = self.b[self.o : self.o + n - 1].decode()
        self.o += n
        return v


def tf_message(b):
    c = Cdr(b)
    out = []
    for _ in range(c.u32()):
        sec, nsec = c.i32(), c.u32()
        parent, child = c.s(), c.s()
        t = [c.f64() for _ in range(3)]
        q = [c.f64() for _ in range(4)]
        out.append((sec, nsec, parent, child, t, q))
    return out


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]


def rotate(q, v):
    p = qmul(qmul(q, [v[0], v[1], v[2], 0.0]), [-q[0], -q[1], -q[2], q[3]])
    return p[:3]


def main(path):
    db = sqlite3.connect(path)
    topics = {i: n for i, n, in db.execute("select id, name from topics")}
    dyn, static = [], {}
    for tid, ts, data in db.execute("select topic_id, timestamp, data from messages order by timestamp"):
        for sec, nsec, parent, child, t, q in tf_message(data):
            if topics[tid] == "/tf_static":
                static[(parent, child)] = (t, q)
            else:
                dyn.append((sec, nsec, parent, child, t, q))
    print("static links:", list(static))
    print("dynamic links:", sorted({(p, c) for _, _, p, c, _, _ in dyn}), len(dyn))
    st, sq = static[("base_footprint", "base_link")]
    rows = []
    for sec, nsec, p, c, t, q in dyn:
        pos = [a + b for a, b in zip(t, rotate(q, st))]
        rows.append((sec, nsec, pos, qmul(q, sq)))
    for k in (0, len(rows) // 2, len(rows) - 1):
        sec, nsec, pos, q = rows[k]
        print("[%d] %d.%09d %s" % (k, sec, nsec, " ".join(repr(v) for v in pos + q)))
    print("sums", [repr(sum(r[2][i] for r in rows)) for i in range(3)])


main(sys.argv[1])
