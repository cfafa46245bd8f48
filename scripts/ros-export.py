#!/usr/bin/env python3
# Writes each magnetometer topic of a ROS bag (ROS 1, or ROS 2 SQLite/MCAP) as CSV with rosbags (an
# independent reader):  python3 scripts/ros-export.py BAG PREFIX   (needs: pip install rosbags)
# rosbags' reading of a bag: each MagneticField / Vector3Stamped topic as a CSV (time_s, x, y, z).
import sys, math
from pathlib import Path
from rosbags.highlevel import AnyReader
with AnyReader([Path(sys.argv[1])]) as r:
    conns = [c for c in r.connections if c.msgtype in ('sensor_msgs/msg/MagneticField', 'geometry_msgs/msg/Vector3Stamped')]
    rows = {}
    for c, t, raw in r.messages(connections=conns):
        m = r.deserialize(raw, c.msgtype)
        v = m.magnetic_field if hasattr(m, 'magnetic_field') else m.vector
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if not all(math.isfinite(x) for x in (v.x, v.y, v.z)): continue
        rows.setdefault(c.topic, []).append((stamp if stamp > 0 else t * 1e-9, v.x, v.y, v.z))
    for k, (topic, rs) in enumerate(rows.items()):
        with open('%s_%d.csv' % (sys.argv[2], k), 'w') as out:
            out.write('time_s,mag_x,mag_y,mag_z\n')
            for t, x, y, z in rs: out.write('%.6f,%r,%r,%r\n' % (t, float(x), float(y), float(z)))
        print(topic, len(rs))
