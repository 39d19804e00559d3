#!/usr/bin/env python3
"""A scripted "person" for pbrl's labelling page: it uses the page's HTTP API the way the page
does (reads the state, fetches the pair's clip, takes a while to decide, posts an answer with its
name and latency) and decides from the pictures alone, as a person watching would.

Its judgement is made for cheetah-run (and other side-view running tasks): the camera follows the
body, so a cheetah running forward (to the right) makes the floor slide to the left. For each half
of the clip it tracks the floor strip (the bottom rows) from frame to frame by the horizontal
shift that best aligns them, sums the shifts, and prefers the half whose floor moved further
left; motion within a quarter pixel is answered "equal".

    scripts/scripted-person.py 127.0.0.1:8377 [--name script] [--think 1.0] [--token T]

It runs until the page has been gone for --patience seconds (the run ended). Needs numpy and
Pillow (both in the setup venv: $PBRL_CACHE/venv/bin/python).
"""

import argparse
import io
import json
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


def mismatch(a, b, ma, mb, s):
    """Mean colour difference between b[x] and a[x + s] over pixels that are floor in both."""
    w = a.shape[1]
    if s >= 0:
        x, y, m = a[:, s:], b[:, : w - s], ma[:, s:] & mb[:, : w - s]
    else:
        x, y, m = a[:, : w + s], b[:, -s:], ma[:, : w + s] & mb[:, -s:]
    return (np.abs(x - y).sum(-1) * m).sum() / max(m.sum(), 1)


def forward_motion(frames, rows=(0.62, 0.82), max_shift=6):
    """Pixels the floor slid left over the clip (positive: the body ran to the right).

    The floor strip (`rows`, as fractions of the height: where the floor is in cheetah-run's
    side camera) of each frame is aligned with a reference frame by the shift that minimises the
    colour difference over floor pixels (the orange body is masked out), refined to sub-pixel by
    a parabola through the three best shifts; the reference moves on after 2 pixels of motion
    so that the periodic checker floor cannot alias.
    """
    h = frames[0].shape[0]
    strips = [f[int(rows[0] * h) : int(rows[1] * h)] for f in frames]
    floor = [st[..., 0] < 120 for st in strips]  # the body is orange (high red)
    total, ref = 0.0, 0
    for t in range(1, len(strips)):
        errs = np.array([mismatch(strips[ref], strips[t], floor[ref], floor[t], s)
                         for s in range(-max_shift, max_shift + 1)])
        i = int(errs.argmin())
        s = float(i - max_shift)
        if 0 < i < len(errs) - 1:
            curv = errs[i - 1] - 2 * errs[i] + errs[i + 1]
            if curv > 0:
                s += 0.5 * (errs[i - 1] - errs[i + 1]) / curv
        if abs(s) >= 2 or t == len(strips) - 1:
            total += s
            ref = t
    return total


def judge(clip_bytes):
    frames = frames_of(clip_bytes)
    half = (frames[0].shape[1] - GAP) // 2
    left = forward_motion([f[:, :half] for f in frames])
    right = forward_motion([f[:, half + GAP :] for f in frames])
    if abs(left - right) < 0.25:
        return "equal", left, right
    return ("left" if left > right else "right"), left, right


def main():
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
