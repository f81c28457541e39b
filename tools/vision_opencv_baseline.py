#!/usr/bin/env python3
"""A plain OpenCV baseline beside skibot's fence detector, on an image set (docs/vision-set.md).

    python3 tools/vision_opencv_baseline.py assets/vision-set-holdout [--json FILE]

The baseline: HSV thresholds for blue and red (fixed, not tuned to any set: hue 100-130 and
0-10 or 170-180, saturation and value at least 80 and 50), a morphological opening, external
contours of at least 20 pixels, the fence's bearing from the contour's centroid (pinhole camera
of the set's field of view, the roll undone about the image centre; the pitch's effect on the
bearing neglected) and its distance from the contour's width. Scored with `skibot vision eval`'s
rules: fences in view, unoccluded and within 15 m are visible; a detection of the right colour
within 3 degrees of bearing finds one; a detection near no fence of its colour is false.
Also times both per frame on this machine (skibot's through `skibot vision detect`, one process
per frame set, so its time includes decoding). Needs opencv-python (cv2) and numpy.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from skibot_exe import skibot  # noqa: E402

FENCE_WIDTH = 0.6


def detect(img, cam):
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    masks = {
        "blue": cv2.inRange(hsv, (100, 80, 50), (130, 255, 255)),
        "red": cv2.inRange(hsv, (0, 80, 50), (10, 255, 255)) | cv2.inRange(hsv, (170, 80, 50), (180, 255, 255)),
    }
    w, h = cam["width"], cam["height"]
    f = 0.5 * w / math.tan(math.radians(cam["fov_deg"]) / 2)
    roll = math.radians(cam["roll_deg"])
    out = []
    for colour, m in masks.items():
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for c in contours:
            area = cv2.contourArea(c)
            if area < 20:
                continue
            mo = cv2.moments(c)
            u, v = mo["m10"] / mo["m00"] - w / 2, mo["m01"] / mo["m00"] - h / 2
            # undo the roll (positive: the image's right side down)
            ur = u * math.cos(roll) + v * math.sin(roll)
            (_, _), (rw, rh), _ = cv2.minAreaRect(c)
            width = max(rw, rh)
            out.append({"color": colour, "bearing_deg": -math.degrees(math.atan2(ur, f)),
                        "distance_m": f * FENCE_WIDTH / max(width, 1.0)})
    return out


def score(frames, detections):
    visible = found = false = 0
    berr = []
    for fr, dets in zip(frames, detections):
        fences = fr["fences"]
        for t in fences:
            if t["in_view"] and not t["occluded"] and t["distance_m"] <= 15.0:
                visible += 1
                near = [d for d in dets if d["color"] == t["color"].lower()
                        and abs(d["bearing_deg"] - t["bearing_deg"]) <= 3.0]
                if near:
                    found += 1
                    berr.append(min(abs(d["bearing_deg"] - t["bearing_deg"]) for d in near))
        for d in dets:
            if not any(d["color"] == t["color"].lower() and abs(d["bearing_deg"] - t["bearing_deg"]) <= 3.0
                       for t in fences):
                false += 1
    return {
        "detection_rate": found / max(visible, 1), "visible": visible,
        "false_per_frame": false / max(len(frames), 1),
        "bearing_error_median_deg": float(np.median(berr)) if berr else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("set")
    ap.add_argument("--json")
    a = ap.parse_args()
    truth = json.load(open(os.path.join(a.set, "truth.json")))
    frames = truth["frames"]
    images = [cv2.imread(os.path.join(a.set, f["image"])) for f in frames]
    # the pipeline's time on decoded frames, best of three passes (beside skibot's detector on
    # the same frames: `cargo bench -p skibot-vision --bench frame`, detect_blender_set)
    t_cv = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        cv = [detect(img, f["camera"]) for img, f in zip(images, frames)]
        t_cv = min(t_cv, (time.perf_counter() - t0) / len(frames))
    # skibot's detector, one process per frame (each with its own camera roll and pitch)
    t0 = time.perf_counter()
    sk = []
    for f in frames:
        c = f["camera"]
        r = subprocess.run([skibot(), "vision", "detect", os.path.join(a.set, f["image"]),
                            f"--roll-deg={c['roll_deg']}", f"--pitch-deg={c['pitch_deg']}",
                            f"--fov-deg={c['fov_deg']}"], capture_output=True, text=True, check=True)
        sk.append([{"color": d["color"].lower(), "bearing_deg": math.degrees(d["bearing"]),
                    "distance_m": d["distance"]} for d in json.loads(r.stdout)[0]["detections"]])
    t_sk = (time.perf_counter() - t0) / len(frames)
    result = {"set": a.set, "frames": len(frames),
              "opencv_hsv_contours": {**score(frames, cv), "ms_per_frame": 1e3 * t_cv},
              "skibot": {**score(frames, sk), "ms_per_frame_with_process_start": 1e3 * t_sk}}
    print(json.dumps(result, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
