#!/usr/bin/env python3
# Writes a DataFlash log as Mission Planner's text export (.log) with pymavlink's reader:
#   python3 scripts/dataflash-text.py LOG.BIN LOG.log   (needs: pip install pymavlink)
# One line per message, "NAME, value, value, …" in the log's order; the values as
# pymavlink decodes them (c, C, e, E divided by 100, L in degrees), the layouts as
# "FMT, type, length, name, types, labels" lines. pymavlink's own text reader
# (DFReader_text) reads the result back; the script checks that it does.
import sys
from pymavlink import DFReader

log = DFReader.DFReader_binary(sys.argv[1], zero_time_base=False)
count = {}
with open(sys.argv[2], 'w') as out:
    while True:
        m = log.recv_msg()
        if m is None:
            break
        name = m.get_type()
        if name == 'FMT':
            out.write('FMT, %d, %d, %s, %s, %s\n' % (m.Type, m.Length, m.Name, m.Format, m.Columns))
            continue
        values = []
        for field, kind in zip(m.get_fieldnames(), m.fmt.format):
            v = getattr(m, field)
            if isinstance(v, bytes):
                v = v.decode('utf-8', 'replace').rstrip('\0')
            if kind in 'cCeE':
                values.append('%.2f' % v)
            elif kind == 'L':
                values.append('%.7f' % v)
            elif isinstance(v, float):
                values.append(repr(v))
            else:
                values.append(str(v))
        out.write(', '.join([name] + values) + '\n')
        count[name] = count.get(name, 0) + 1
back = DFReader.DFReader_text(sys.argv[2])
mags = 0
while True:
    m = back.recv_match(type='MAG')
    if m is None:
        break
    mags += 1
assert mags == count.get('MAG', 0), (mags, count.get('MAG'))
print('%s: %d messages, %d MAG read back by DFReader_text' % (sys.argv[2], sum(count.values()), mags))
