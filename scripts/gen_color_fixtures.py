#!/usr/bin/env python3
"""Golden fixtures for the colour-image readers (runtime/tests/color.rs).

Writes runtime/tests/golden/color/: two small JPEGs of a smooth colour pattern (4:4:4 and 4:2:0
chroma subsampling, quality 92) and expected.json with the RGB values that Pillow (libjpeg-turbo)
decodes from them, which our reader (zune-jpeg) must match to within a few levels.

Run: python3 -m venv /tmp/pil && /tmp/pil/bin/pip install pillow==11.0.0 &&
     /tmp/pil/bin/python scripts/gen_color_fixtures.py
"""
import json
import math
import os

from PIL import Image

W, H = 40, 24
OUT = os.path.join(os.path.dirname(__file__), "..", "runtime", "tests", "golden", "color")


def pattern():
    im = Image.new("RGB", (W, H))
    for y in range(H):
        for x in range(W):
            r = int(round(255 * x / (W - 1)))
            g = int(round(255 * y / (H - 1)))
            b = int(round(127.5 + 127.5 * math.sin(x * 0.3 + y * 0.2)))
            im.putpixel((x, y), (r, g, b))
    return im


def main():
    os.makedirs(OUT, exist_ok=True)
    im = pattern()
    expected = {"width": W, "height": H, "pillow": Image.__version__, "files": {}}
    for name, subsampling in [("pattern444.jpg", 0), ("pattern420.jpg", 2)]:
        path = os.path.join(OUT, name)
        im.save(path, "JPEG", quality=92, subsampling=subsampling)
        back = Image.open(path).convert("RGB")
        expected["files"][name] = [list(back.getpixel((x, y))) for y in range(H) for x in range(W)]
    with open(os.path.join(OUT, "expected.json"), "w") as f:
        json.dump(expected, f, separators=(",", ":"))
        f.write("\n")


if __name__ == "__main__":
    main()
