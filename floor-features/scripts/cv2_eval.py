#!/usr/bin/env python3
"""OpenCV's SIFT on the PNGs that `cargo run -p floor-features --example sift_quality -- gen DIR` wrote.

Writes DIR/cv2/NAME.json in the format of our `sift` example (x, y, size, angle in radians,
response, descriptor) and prints single-thread timings of cv2.SIFT_create(nfeatures) at
808x608 and 404x304 (DIR/base.png, DIR/base404.png: the bench's images), wall and on-CPU.

    pip install opencv-python-headless numpy
    python3 floor-features/scripts/cv2_eval.py DIR [--n 256] [--reps 30]
"""
import argparse
import json
import math
import os
import statistics
import time

import cv2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--n", type=int, default=256)
    ap.add_argument("--reps", type=int, default=30)
    a = ap.parse_args()
    cv2.setNumThreads(1)
    out = os.path.join(a.dir, "cv2")
    os.makedirs(out, exist_ok=True)
    sift = cv2.SIFT_create(a.n)
    for f in sorted(os.listdir(a.dir)):
        if not f.endswith(".png"):
            continue
        img = cv2.imread(os.path.join(a.dir, f), cv2.IMREAD_GRAYSCALE)
        kps, des = sift.detectAndCompute(img, None)
        rows = []
        for k, d in zip(kps, des):
            rows.append({
                "x": k.pt[0], "y": k.pt[1], "size": k.size,
                "angle": math.radians(k.angle), "response": k.response,
                "descriptor": [int(round(v)) for v in d],
            })
        with open(os.path.join(out, f[:-4] + ".json"), "w") as fh:
            json.dump({"image": f, "keypoints": rows}, fh)
    print(f"cv2 {cv2.__version__}, threads {cv2.getNumThreads()}, nfeatures {a.n}")
    for w, h in [(808, 608), (404, 304)]:
        path = os.path.join(a.dir, "base.png" if (w, h) == (808, 608) else f"base{w}.png")
        im = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        ts, cs = [], []
        for _ in range(a.reps):
            t, c = time.perf_counter(), time.thread_time()
            sift.detectAndCompute(im, None)
            ts.append(time.perf_counter() - t)
            cs.append(time.thread_time() - c)
        print(f"{w}x{h}: wall min {min(ts) * 1e3:.2f} ms, median {statistics.median(ts) * 1e3:.2f} ms; "
              f"on-CPU mean {statistics.mean(cs) * 1e3:.2f} ms over {a.reps} frames")


if __name__ == "__main__":
    main()
