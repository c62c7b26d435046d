#!/usr/bin/env python3
"""The tables of scripts/reproduce-paper.sh: reads OUT/runs/*.json (`floor eval --json`) and
OUT/models/*.json (floor-train logs), writes OUT/tables/*.csv for the plots and prints the
markdown of every table, the paper's reported figures beside our runs."""

import csv
import json
import os
import subprocess
import sys

OUT = sys.argv[1]

# The paper's reported figures (graph-floor-localization.tex): position in metres, rotation
# in degrees, failure rate in per cent, runtime graph -> position in ms.
PAPER_NODES = {  # its Table 1: N used in training, no curriculum, k = 15
    16: (0.0207, 1.1218, 10.22), 32: (0.0131, 0.827, 2.52), 64: (0.0105, 0.7154, 0.76),
    128: (0.0101, 0.8908, 0.13), 192: (0.0098, 0.9097, 0.09), 256: (0.0104, 0.8774, 0.0),
    320: (0.0144, 0.9257, 1.72), 512: (0.0172, 1.0462, 3.01),
}
PAPER_CL = {  # its Table 2: with the curriculum
    64: (0.0105, 0.8216, 0.22), 128: (0.01, 0.9647, 0.0), 192: (0.01, 0.9463, 0.0),
    256: (0.01, 0.8671, 0.0),
}
PAPER_MAP_NODES = {  # its Table 3: map node count, GCN trained at 256 with the curriculum
    16: (0.0139, 1.0935, 5.31), 32: (0.0109, 0.8582, 0.72), 64: (0.0102, 0.9701, 0.09),
    128: (0.0101, 0.9576, 0.04), 192: (0.0099, 0.9739, 0.0), 256: (0.01, 0.8671, 0.0),
    320: (0.0101, 0.9894, 0.0), 512: (0.0102, 1.0287, 0.0),
}
PAPER_K = {  # its Table 4: neighbours, position, rotation, runtime
    3: (0.0064, 0.3944, 75.93), 7: (0.0086, 0.6985, 80.66), 9: (0.009, 0.7534, 85.11),
    11: (0.0094, 0.8043, 87.96), 15: (0.01, 0.8671, 90.58), 19: (0.0108, 1.0237, 92.32),
}
PAPER_BASELINE = (0.0055, 0.3376, 3110.6)


def run(name):
    path = os.path.join(OUT, "runs", name + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def model(name):
    path = os.path.join(OUT, "models", name + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        log = json.load(f)
    seconds = None
    sp = os.path.join(OUT, "models", name + ".seconds")
    if os.path.exists(sp):
        with open(sp) as f:
            seconds = int(f.read().strip())
    return log["summary"], seconds


def num(v, digits):
    return "-" if v is None else f"{v:.{digits}f}"


MISSING = []


def cell(r):
    """position mm / rotation deg / failed %, of one eval run."""
    if r is None:
        MISSING.append(1)
        return "not run"
    if r["failure_rate"] >= 1.0:
        return "every frame failed"
    return (f"{r['median_position_mm']:.3g} / {r['median_rotation_deg']:.3g} / "
            f"{100 * r['failure_rate']:.1f} %")


def paper_cell(p):
    return f"{1e3 * p[0]:.1f} / {p[1]:.3f} / {p[2]:.2f} %"


def recall(r):
    if r is None:
        return "-"
    return ", ".join(f"@{k} {v:.2f}" for k, v in r["recall"])


def trained(name):
    m = model(name)
    if m is None:
        return "-"
    s, seconds = m
    at3 = s["best"]["at"][1]
    t = f"{seconds} s" if seconds is not None else f"{s['train_seconds']:.0f} s"
    return f"best epoch {s['best_epoch']} of {s['epochs']}, val r@3 {at3:.3f}, {t}"


def row(cells):
    return "| " + " | ".join(str(c) for c in cells) + " |"


def metrics(r):
    if r is None or r["failure_rate"] >= 1.0:
        return {"median_position_mm": "", "median_rotation_deg": "", "failure_percent":
                "" if r is None else 100.0, "graph_to_pose_ms": ""}
    return {
        "median_position_mm": r["median_position_mm"],
        "median_rotation_deg": r["median_rotation_deg"],
        "failure_percent": 100 * r["failure_rate"],
        "graph_to_pose_ms": r["graph_to_pose"]["median_ms"],
    }


def write_csv(name, x, rows):
    fields = [x, "config", "median_position_mm", "median_rotation_deg", "failure_percent",
              "graph_to_pose_ms"]
    with open(os.path.join(OUT, "tables", name + ".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow(r)


def paper_metrics(p, runtime=None):
    return {"median_position_mm": 1e3 * p[0], "median_rotation_deg": p[1],
            "failure_percent": p[2] if runtime is None else "", "graph_to_pose_ms":
            runtime if runtime is not None else ""}


def present(prefix):
    names = [f[:-5] for f in os.listdir(os.path.join(OUT, "runs")) if f.endswith(".json")]
    vals = sorted({int(n[len(prefix):].split("-")[0]) for n in names if n.startswith(prefix)
                   and n[len(prefix):].split("-")[0].isdigit()})
    return vals


def commit():
    """The commit the run's binaries were built from (OUT/commit), else HEAD."""
    path = os.path.join(OUT, "commit")
    if os.path.exists(path):
        with open(path) as f:
            return f.read().strip()
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


print(f"Tables of `bash scripts/reproduce-paper.sh {OUT}` at commit {commit()}.")
print("Cells: median position error (mm) / median rotation error (deg) / failed frames.")
print("The paper's figures are its reported ones (its floor and camera); ours are measured on")
print("the evaluation floor this script rendered.\n")

# Summary.
k3p, k3o, base = run("k-paper-k3"), run("k-ours-k3"), run("baseline-k3")
print("## Summary: N = 256, k = 3\n")
print(row(["", "the paper (reported)", "the paper's configuration (our run)", "our default",
           "the paper's baseline (our run, the short query set)"]))
print(row(["---"] * 5))
print(row(["median position (mm)", "6.4", num(k3p and k3p["median_position_mm"], 3),
           num(k3o and k3o["median_position_mm"], 4), num(base and base["median_position_mm"], 4)]))
print(row(["median rotation (deg)", "0.3944", num(k3p and k3p["median_rotation_deg"], 4),
           num(k3o and k3o["median_rotation_deg"], 4),
           num(base and base["median_rotation_deg"], 4)]))
print(row(["failed frames (%)", "0.0 (its Table 3, N = 256)",
           num(k3p and 100 * k3p["failure_rate"], 1), num(k3o and 100 * k3o["failure_rate"], 1),
           num(base and 100 * base["failure_rate"], 1)]))
print(row(["graph -> pose median (ms)", "75.93", num(k3p and k3p["graph_to_pose"]["median_ms"], 2),
           num(k3o and k3o["graph_to_pose"]["median_ms"], 2),
           num(base and base["graph_to_pose"]["median_ms"], 2)]))
print(row(["image -> pose median (ms)", "-", num(k3p and k3p["total"]["median_ms"], 2),
           num(k3o and k3o["total"]["median_ms"], 2), num(base and base["total"]["median_ms"], 2)]))
print()

# Table 1.
nodes = present("nodes-paper-n")
print("## Node count used in training (the paper's Table 1: no curriculum, k = 15)\n")
print(row(["N", "the paper (reported)", "the paper's configuration, k = 15", "its training",
           "our default (k = 3)", "our model alone (embedding kNN, k = 3)", "its training"]))
print(row(["---"] * 7))
rows = []
for n in nodes:
    rp, ro, rk = run(f"nodes-paper-n{n}"), run(f"nodes-ours-n{n}"), run(f"nodes-oursknn-n{n}")
    p = PAPER_NODES.get(n)
    print(row([n, paper_cell(p) if p else "-", cell(rp), trained(f"paper-n{n}-nocl"), cell(ro),
               cell(rk), trained(f"ours-n{n}")]))
    if p:
        rows.append({"nodes": n, "config": "paper (reported)", **paper_metrics(p)})
    rows.append({"nodes": n, "config": "paper configuration", **metrics(rp)})
    rows.append({"nodes": n, "config": "our default", **metrics(ro)})
    rows.append({"nodes": n, "config": "our model alone", **metrics(rk)})
write_csv("nodes", "nodes", rows)
print()

# Table 2.
print("## Curriculum against none (the paper's Table 2; contrastive loss, no mining, k = 15)\n")
print(row(["N", "the paper with curriculum (reported)", "the paper's configuration with curriculum",
           "its training", "without curriculum", "its training"]))
print(row(["---"] * 6))
for n in present("cl-paper-n"):
    p = PAPER_CL.get(n)
    print(row([n, paper_cell(p) if p else "-", cell(run(f"cl-paper-n{n}")),
               trained(f"paper-n{n}"), cell(run(f"nodes-paper-n{n}")),
               trained(f"paper-n{n}-nocl")]))
ro, rn = run("cl-ours-n256"), run("cl-ours-n256-nocl")
print(f"\nOur model alone (embedding kNN, k = 3, N = 256): with its curriculum {cell(ro)}, "
      f"recall {recall(ro)} ({trained('ours-n256')}); without {cell(rn)}, recall {recall(rn)} "
      f"({trained('ours-n256-nocl')}).\n")

# Table 3.
rows = []
print("## The map's node count, the GCN trained at 256 (the paper's Table 3; k = 15 for its "
      "pipeline)\n")
print(row(["N", "the paper (reported)", "the paper's configuration (models/paper.fgcn)",
           "our default (models/default.fgcn, k = 3)"]))
print(row(["---"] * 4))
for n in present("mapnodes-paper-n"):
    rp, ro = run(f"mapnodes-paper-n{n}"), run(f"mapnodes-ours-n{n}")
    p = PAPER_MAP_NODES.get(n)
    print(row([n, paper_cell(p) if p else "-", cell(rp), cell(ro)]))
    if p:
        rows.append({"nodes": n, "config": "paper (reported)", **paper_metrics(p)})
    rows.append({"nodes": n, "config": "paper configuration", **metrics(rp)})
    rows.append({"nodes": n, "config": "our default", **metrics(ro)})
write_csv("map_nodes", "nodes", rows)
print()

# Table 4.
rows = []
print("## Neighbours k, with runtime (the paper's Table 4; N = 256)\n")
print(row(["k", "the paper (reported): mm / deg / graph -> position ms",
           "the paper's configuration", "graph -> pose median (ms)", "our default",
           "graph -> pose median (ms)", "our model alone (embedding kNN)",
           "graph -> pose median (ms)"]))
print(row(["---"] * 8))
for k in present("k-paper-k"):
    rp, ro, rk = run(f"k-paper-k{k}"), run(f"k-ours-k{k}"), run(f"k-oursknn-k{k}")
    p = PAPER_K.get(k)
    gp = lambda r: num(r and r["graph_to_pose"]["median_ms"], 3)
    print(row([k, f"{1e3 * p[0]:.1f} / {p[1]:.4f} / {p[2]:.2f}" if p else "-", cell(rp), gp(rp),
               cell(ro), gp(ro), cell(rk), gp(rk)]))
    if p:
        rows.append({"k": k, "config": "paper (reported)", **paper_metrics(p, runtime=p[2])})
    rows.append({"k": k, "config": "paper configuration", **metrics(rp)})
    rows.append({"k": k, "config": "our default", **metrics(ro)})
    rows.append({"k": k, "config": "our model alone", **metrics(rk)})
write_csv("neighbours", "k", rows)
b, bo = run("baseline-k3"), run("baseline-ours-k3")
print(f"\nThe paper's baseline (descriptor distances to every map image), k = 3, on the short "
      f"query set ({b and b['frames']} frames of the same drive): reported "
      f"{1e3 * PAPER_BASELINE[0]:.1f} mm / {PAPER_BASELINE[1]} deg, {PAPER_BASELINE[2]} ms; "
      f"our run {cell(b)}, graph -> pose {num(b and b['graph_to_pose']['median_ms'], 2)} ms; "
      f"our default on the same frames {cell(bo)}, "
      f"{num(bo and bo['graph_to_pose']['median_ms'], 2)} ms.\n")

# Table 5.
print("## The paper pipeline's DBSCAN radius over the neighbours' positions (N = 256)\n")
print("The paper's pipeline with its model, and the same pipeline with our model's embedding "
      "(`--paper --model models/default.fgcn`): the pose stage alone, behind a retrieval that "
      "works.\n")
print(row(["radius (mm)", "k = 3", "k = 15", "our model's retrieval, k = 3",
           "our model's retrieval, k = 15"]))
print(row(["---"] * 5))
for r in present("radius-paper-r"):
    print(row([r] + [cell(run(f"radius-{m}-r{r}-k{k}")) for m in ("paper", "ourmodel")
                     for k in (3, 15)]))
print()

# Table 6.
print("## Our defaults, one change per row (N = 256, k = 3)\n")
print(row(["row", "mm / deg / failed", "recall", "graph -> pose median (ms)",
           "image -> pose median (ms)"]))
print(row(["---"] * 5))
for name, what in [
    ("ours-default", "default: feature voting, top 4 re-ranked by inliers, estimator per "
                     "neighbour, projected positions"),
    ("ours-voting-norerank", "feature voting, no re-ranking"),
    ("ours-knn", "embedding kNN, no re-ranking (the paper's retrieval)"),
    ("ours-knn-rerank", "embedding kNN, top 4 re-ranked"),
    ("ours-rigid", "rigid fits"),
    ("ours-similarity", "similarity fits"),
    ("ours-homography", "homographies (the paper's)"),
    ("ours-neighbour-positions", "the neighbours' own positions (the paper's)"),
    ("ours-fast", "fast SIFT map and queries"),
    ("ours-knn-fast-model-fast", "embedding kNN, fast SIFT map and queries (the mode the "
                                 "committed model was trained on)"),
    ("ours-knn-upsampled-model", "embedding kNN, a model trained on upsampled SIFT, upsampled "
                                 "map and queries"),
]:
    r = run(name)
    print(row([what, cell(r), recall(r), num(r and r["graph_to_pose"]["median_ms"], 3),
               num(r and r["total"]["median_ms"], 2)]))
print()

# Table 7.
print("## Our encoder's choices against the paper's (retrieval recall, held-out queries)\n")
print("One change from our default training command per model (`ours-n256-*`); `paper-n256` is "
      "the paper's configuration; the committed models last. Recall@1 / @3 / @5 / @15, a "
      "retrieved map image relevant when it covers half the query's footprint; asphalt is a "
      "floor kind no model was trained on.\n")
rp = os.path.join(OUT, "runs", "recall.md")
if os.path.exists(rp):
    with open(rp) as f:
        print(f.read().replace(OUT + "/", ""))
else:
    MISSING.append(1)
    print("not run\n")

if MISSING:
    print(f"{len(MISSING)} cells have no run", file=sys.stderr)
    sys.exit(1)
