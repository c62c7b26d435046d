#!/usr/bin/env python3
"""Writes tests/data/texture128_cv2.txt: OpenCV's SIFT (all keypoints, default settings) on
tests/data/texture128.png (made by `cargo run --example gen_texture -- tests/data/texture128.png 128 96 77`).

One line per keypoint: x y size angle_deg response octave descriptor_hex (128 bytes).

    pip install opencv-python-headless numpy
    python3 floor-features/scripts/make_known_answers.py
"""
import os

import cv2

here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data")
img = cv2.imread(os.path.join(here, "texture128.png"), cv2.IMREAD_GRAYSCALE)
cv2.setNumThreads(1)
kps, des = cv2.SIFT_create().detectAndCompute(img, None)
with open(os.path.join(here, "texture128_cv2.txt"), "w") as f:
    f.write(f"# OpenCV {cv2.__version__} SIFT_create() on texture128.png: x y size angle_deg response octave descriptor_hex\n")
    for k, d in zip(kps, des):
        hexd = bytes(int(round(v)) for v in d).hex()
        f.write(f"{k.pt[0]:.6f} {k.pt[1]:.6f} {k.size:.6f} {k.angle:.6f} {k.response:.9f} {k.octave} {hexd}\n")
print(len(kps), "keypoints")
