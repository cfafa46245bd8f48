#!/usr/bin/env python3
# Writes a DataFlash log's MAG as raw-field CSVs with pymavlink (an independent reader):
#   python3 scripts/dataflash-export.py LOG.BIN PREFIX   (needs: pip install pymavlink numpy)
# pymavlink's reading of a DataFlash log: MAG rebuilt to raw with the PARM values in force
# (raw = M^-1 (MAG - MO) / s - OFS), one CSV per instance.
import sys, numpy as np
from pymavlink import mavutil
log = mavutil.mavlink_connection(sys.argv[1])
params = {}
rows = {}
while True:
    m = log.recv_match(type=['PARM', 'MAG'])
    if m is None: break
    if m.get_type() == 'PARM':
        params[m.Name] = m.Value; continue
    i = getattr(m, 'I', 0)
    n = '' if i == 0 else str(i + 1)
    p = lambda k: params.get('COMPASS_' + k, 0.0)
    d = [p('DIA%s_%s' % (n, a)) for a in 'XYZ']; o = [p('ODI%s_%s' % (n, a)) for a in 'XYZ']
    M = np.eye(3) if d == [0, 0, 0] else np.array([[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]])
    s = p('SCALE' + n); s = s if 1/1.5 <= s <= 1.5 else 1.0
    f = np.array([m.MagX - m.MOX, m.MagY - m.MOY, m.MagZ - m.MOZ], float)
    raw = np.linalg.solve(M, f) / s - np.array([m.OfsX, m.OfsY, m.OfsZ])
    rows.setdefault(i, []).append((m.TimeUS * 1e-6, *raw))
for i, r in rows.items():
    with open('%s_raw_%d.csv' % (sys.argv[2], i), 'w') as out:
        out.write('time_s,mag_x,mag_y,mag_z\n')
        for t, x, y, z in r: out.write('%.6f,%r,%r,%r\n' % (t, float(x), float(y), float(z)))
    print(i, len(r))
