"""Decodes an animated PNG with Pillow (an independent APNG reader: it applies each frame's
region, blend and dispose operations) and prints every composed frame as JSON: {"fps": …,
"frames": [[r, g, b, r, g, b, …], …]}."""
import json
import sys

from PIL import Image

im = Image.open(sys.argv[1])
frames = []
for i in range(im.n_frames):
    im.seek(i)
    frames.append(list(im.convert("RGB").tobytes()))
print(json.dumps({"fps": 1000.0 / im.info["duration"], "frames": frames}))
