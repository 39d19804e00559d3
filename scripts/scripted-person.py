#!/usr/bin/env python3
"""A scripted "person" for pbrl's labelling page: it uses the page's HTTP API the way the page
does (reads the state, fetches the pair's clip, takes a while to decide, posts an answer with its
name and latency) and decides from the pictures alone, as a person watching would.

Its judgement is made for cheetah-run (and other side-view running tasks): the camera follows the
body, so a cheetah running forward (to the right) makes the floor slide to the left. For each half
of the clip it tracks the floor from frame to frame (see forward_motion), sums the shifts, and
prefers the half whose floor moved further left; within one pixel it answers "equal".

    scripts/scripted-person.py 127.0.0.1:8377 [--name script] [--think 1.0] [--token T]

It runs until the page has been gone for --patience seconds (the run ended).

    scripts/scripted-person.py --check RUN PREFS.jsonl

scores the judge on RUN's clips against the true motion (PREFS from `pbrl prefs export RUN`). Needs numpy and
Pillow (both in the setup venv: $PBRL_CACHE/venv/bin/python).
"""

import argparse
import io
import json
import os
import sys
import time
import urllib.error
import urllib.request

import numpy as np
from PIL import Image, ImageSequence

GAP = 8  # pixels between the two halves of a clip (pbrl_sim::render::Frame::side_by_side)


def request(base, path, token, body=None):
    url = base + path
    headers = {"Content-Type": "application/json"}
    if token:
        headers["Authorization"] = "Bearer " + token
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers=headers, method="POST" if data else "GET")
    with urllib.request.urlopen(req, timeout=30) as r:
        return r.read()


def frames_of(clip_bytes):
    """The clip's frames as float RGB arrays (H, W, 3)."""
    img = Image.open(io.BytesIO(clip_bytes))
    return [np.asarray(f.convert("RGB"), dtype=np.float64) for f in ImageSequence.Iterator(img)]


def median3(g):
    """3x3 median filter: removes the skybox's single-pixel stars, keeps the floor's edges."""
    h, w = g.shape
    p = np.pad(g, 1, mode="edge")
    return np.median(np.stack([p[i:i + h, j:j + w] for i in range(3) for j in range(3)]), axis=0)


def prepare(frame, top=0.45):
    """Grey lower part of a frame without stars, and a mask of the pixels that are not the
    (orange, high-red) body."""
    h = frame.shape[0]
    lo = int(top * h)
    return median3(frame[lo:].mean(-1)), frame[lo:, :, 0] <= 120


def mismatch(a, b, ma, mb, dx, dy):
    """Mean grey difference between b[y, x] and a[y + dy, x + dx] where neither is body."""
    h, w = a.shape
    ya, yb = slice(max(dy, 0), h + min(dy, 0)), slice(max(-dy, 0), h + min(-dy, 0))
    xa, yx = slice(max(dx, 0), w + min(dx, 0)), slice(max(-dx, 0), w + min(-dx, 0))
    m = ma[ya, xa] & mb[yb, yx]
    return (np.abs(a[ya, xa] - b[yb, yx]) * m).sum() / max(m.sum(), 1)


def forward_motion(frames, max_dx=6, max_dy=8):
    """Pixels the floor slid left over the clip (positive: the body ran to the right).

    The camera follows the body's centre of mass in x and z, so the floor (and its faint checker
    edges) slides sideways and the floor band moves up and down, while the skybox stays put.
    After the stars are filtered out, each frame's lower part is aligned with a reference frame by
    the (dx, dy) shift with the least grey difference over non-body pixels; dx is refined to
    sub-pixel by a parabola, and the reference moves on after 2 pixels so that the periodic
    checker floor cannot alias.
    """
    prepared = [prepare(f) for f in frames]
    total, ref = 0.0, 0
    for t in range(1, len(prepared)):
        (a, ma), (b, mb) = prepared[ref], prepared[t]
        errs = np.array([[mismatch(a, b, ma, mb, dx, dy) for dx in range(-max_dx, max_dx + 1)]
                         for dy in range(-max_dy, max_dy + 1)])
        iy, ix = np.unravel_index(errs.argmin(), errs.shape)
        row, s = errs[iy], float(ix - max_dx)
        if 0 < ix < len(row) - 1:
            curv = row[ix - 1] - 2 * row[ix] + row[ix + 1]
            if curv > 0:
                s += 0.5 * (row[ix - 1] - row[ix + 1]) / curv
        if abs(s) >= 2 or t == len(prepared) - 1:
            total += s
            ref = t
    return total


def judge(clip_bytes):
    frames = frames_of(clip_bytes)
    half = (frames[0].shape[1] - GAP) // 2
    left = forward_motion([f[:, :half] for f in frames])
    right = forward_motion([f[:, half + GAP :] for f in frames])
    if abs(left - right) < 1.0:
        return "equal", left, right
    return ("left" if left > right else "right"), left, right


def check(run, prefs):
    """How well the judge reads cheetah-run clips: its answers on RUN's clips against each pair's
    true forward displacement (sum of the rootx velocity, observation index 8, times the 0.01 s
    step) from `pbrl prefs export RUN` (pairs answered "can't tell" are not in it)."""
    clips = sorted(os.listdir(os.path.join(run, "clips")))
    pairs = [json.loads(line) for line in open(prefs)]
    est, truth = [], []
    for name, pair in zip(clips, pairs):
        _, left, right = judge(open(os.path.join(run, "clips", name), "rb").read())
        disp = [np.array(pair[k]["obs"]).reshape(-1, pair[k]["obs_dim"])[:, 8].sum() * 0.01
                for k in ("first", "second")]
        est.append(left - right)
        truth.append(disp[0] - disp[1])
    est, truth = np.array(est), np.array(truth)
    agree = np.mean(np.sign(est) == np.sign(truth))
    print(f"{len(est)} clips: correlation of the judge's motion difference with the true "
          f"displacement difference {np.corrcoef(est, truth)[0, 1]:.3f}, same sign {agree:.3f}, "
          f"{np.mean(np.abs(est) < 1.0):.3f} answered equal")


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--check":
        check(sys.argv[2], sys.argv[3])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("addr", help="where the labelling page listens, e.g. 127.0.0.1:8377")
    ap.add_argument("--name", default="script", help="annotator name stored with each label")
    ap.add_argument("--think", type=float, default=1.0, help="seconds spent on each pair")
    ap.add_argument("--token", default=None)
    ap.add_argument("--patience", type=float, default=20.0,
                    help="stop after the page has been unreachable this long")
    args = ap.parse_args()
    base = "http://" + args.addr
    q = "?token=" + args.token if args.token else ""
    gone_since, answered = None, 0
    while True:
        try:
            state = json.loads(request(base, "/api/state" + q, args.token))
            gone_since = None
        except (urllib.error.URLError, ConnectionError, OSError):
            gone_since = gone_since or time.time()
            if time.time() - gone_since > args.patience:
                print(f"scripted person: page gone; {answered} pairs answered", flush=True)
                return 0
            time.sleep(0.5)
            continue
        qid = state.get("next")
        if qid is None:
            time.sleep(0.5)
            continue
        t0 = time.time()
        clip = request(base, f"/api/clip/{qid}{q}", args.token)
        answer, left, right = judge(clip)
        time.sleep(max(0.0, args.think - (time.time() - t0)))
        latency = int(1000 * (time.time() - t0))
        body = {"query_id": qid, "answer": answer, "annotator": args.name, "latency_ms": latency}
        try:
            res = json.loads(request(base, "/api/label" + q, args.token, body))
        except urllib.error.HTTPError as e:
            print(f"scripted person: query {qid}: {e.code} {e.read().decode()}", flush=True)
            time.sleep(0.5)
            continue
        answered += 1
        print(f"scripted person: query {qid}: floor moved {left:+.1f} px (left clip) vs "
              f"{right:+.1f} px (right clip) -> {res['answer']}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
