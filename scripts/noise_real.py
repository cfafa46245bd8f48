#!/usr/bin/env python3
"""Before/after of the noise correction on real noisy recordings: `magfit fit FILE --format json`
with two builds; prints offset, matrix and prediction changes, and the noise bias part.

    scripts/noise_real.py MAGFIT_BEFORE MAGFIT_AFTER FILE...
"""
import json, subprocess, sys
before, after, files = sys.argv[1], sys.argv[2], sys.argv[3:]
print("| recording | samples | residual % | predicted before → after % | bias part % | offset moved (% of F) | matrix moved (max elem) | verdict before → after |")
print("|---|---|---|---|---|---|---|---|")
for f in files:
    out = []
    for m in (before, after):
        r = subprocess.run([m, "fit", f, "--format", "json"], capture_output=True, text=True)
        try:
            out.append(json.loads(r.stdout))
        except ValueError:
            out.append(None)
    if None in out:
        print(f"| {f} | (not read: {r.stderr.strip()[:60]}) |"); continue
    b, a = out
    F = a["field"]
    off = max(abs(x - y) for x, y in zip(a["offset"], b["offset"])) / F * 100
    mat = max(abs(x - y) for ra, rb in zip(a["matrix"], b["matrix"]) for x, y in zip(ra, rb))
    bias = (a.get("prediction") or {}).get("bias", 0.0) * 100
    pe = lambda d: "—" if d["predicted_error"] is None else f"{d['predicted_error']*100:.2f}"
    name = f.split("/real/")[-1]
    print(f"| {name} | {a['samples']} | {a['residual_rms']*100:.2f} | {pe(b)} → {pe(a)} | {bias:.3f} | {off:.3f} | {mat:.5f} | {b['verdict']} → {a['verdict']} |")
