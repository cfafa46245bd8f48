#!/usr/bin/env python3
"""The noise grids: `magfit simulate --random-distortion` at field 50, then
`magfit fit --truth`; prints actual vs predicted ε and the verdict per case, and the
summary (accepted, accepted > 1 %, actual ≤ predicted among the accepted).

    scripts/noise_grid.py MAGFIT [issue|wide] [--csv out.csv]
"""
import re, subprocess, sys, tempfile, os, itertools

magfit = sys.argv[1]
grid = sys.argv[2] if len(sys.argv) > 2 else "issue"
out_csv = sys.argv[sys.argv.index("--csv") + 1] if "--csv" in sys.argv else None
if grid == "issue":
    coverages = ["full", "walk", "cap:120"]
    ns = [1000, 10000, 30000]
    sigmas = [1.0, 2.0, 3.0, 4.0]  # 2–8 % of the field
    correlations = [0.0]
    seeds = [1, 2, 3]
else:  # the wide grid of deliverable 2
    coverages = ["full", "walk", "cap:90", "cap:150", "band:60", "circles:3"]
    ns = [300, 3000, 30000, 100000]
    sigmas = [0.25, 1.0, 2.0, 4.0]  # 0.5–8 % of the field
    correlations = [0.0, 0.9]
    seeds = [1, 2]

rows = []
tmp = tempfile.mkdtemp()
for cov, n, sigma, rho, seed in itertools.product(coverages, ns, sigmas, correlations, seeds):
    csv, truth = os.path.join(tmp, "s.csv"), os.path.join(tmp, "t.json")
    sim = [magfit, "simulate", "--random-distortion", "--noise", str(sigma), "--seed", str(seed),
           "--coverage", cov, "-n", str(n), "--truth", truth, "-o", csv]
    if rho:
        sim += ["--correlation", str(rho)]
    subprocess.run(sim, check=True, capture_output=True)
    r = subprocess.run([magfit, "fit", csv, "--truth", truth], capture_output=True, text=True)
    text = r.stdout
    pred = re.search(r"error\s+predicted ([0-9.]+) %", text)
    act = re.search(r"vs truth\s+ε ([0-9.]+) %", text)
    verdict = re.search(r"verdict\s+(\w+)", text)
    row = dict(coverage=cov, n=n, sigma=sigma, rho=rho, seed=seed,
               predicted=float(pred.group(1)) if pred else float("nan"),
               actual=float(act.group(1)) if act else float("nan"),
               verdict=verdict.group(1) if verdict else "ERROR")
    rows.append(row)
    print("{coverage:9} {n:6} σ={sigma:4} ρ={rho:3} seed {seed}: actual {actual:6.2f} % predicted {predicted:6.2f} % {verdict}".format(**row), flush=True)

acc = [r for r in rows if r["verdict"] == "ACCEPT"]
over = [r for r in acc if r["actual"] > 1.0]
within = [r for r in acc if r["actual"] <= r["predicted"]]
print(f"\nfits {len(rows)}, accepted {len(acc)}, accepted > 1 %: {len(over)}, "
      f"actual ≤ predicted among accepted: {len(within)}/{len(acc)} = {100*len(within)/max(1,len(acc)):.0f} %")
allw = [r for r in rows if r["actual"] <= r["predicted"]]
print(f"actual ≤ predicted among all: {len(allw)}/{len(rows)}")
# Per cell (coverage, n, σ): the ranges over seeds.
print("\n| coverage | N | σ (% of F) | actual % | predicted % | accepted |")
print("|---|---|---|---|---|---|")
for cov, n, sigma, rho in itertools.product(coverages, ns, sigmas, correlations):
    cell = [r for r in rows if (r["coverage"], r["n"], r["sigma"], r["rho"]) == (cov, n, sigma, rho)]
    a = [r["actual"] for r in cell]; p = [r["predicted"] for r in cell]
    k = sum(r["verdict"] == "ACCEPT" for r in cell)
    tag = f"{cov}{' ρ ' + str(rho) if rho else ''}"
    print(f"| {tag} | {n} | {sigma/50*100:.1f} | {min(a):.2f}–{max(a):.2f} | {min(p):.2f}–{max(p):.2f} | {k}/{len(cell)} |")
if out_csv:
    with open(out_csv, "w") as f:
        f.write("coverage,n,sigma,rho,seed,actual,predicted,verdict\n")
        for r in rows:
            f.write("{coverage},{n},{sigma},{rho},{seed},{actual},{predicted},{verdict}\n".format(**r))
