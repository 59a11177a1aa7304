#!/usr/bin/env python3
"""Render a `ganslam vectorize` plan.svg to PNG with Debian's headless chromium.

    python3 scripts/render_svg.py OUT/plan.svg plan.png [PX_PER_M]   (default 40 px per metre)

Needs `apt-get install -y chromium`.
"""
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def main(svg: Path, png: Path, px_per_m: float) -> int:
    chrome = shutil.which("chromium") or shutil.which("chromium-browser")
    if not chrome:
        sys.exit("chromium not found: apt-get install -y chromium")
    head = svg.read_text()[:1000]
    w_mm = float(re.search(r'width="([0-9.]+)mm"', head).group(1))
    h_mm = float(re.search(r'height="([0-9.]+)mm"', head).group(1))
    w, h = round(w_mm / 1000 * px_per_m), round(h_mm / 1000 * px_per_m)
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "page.html"
        page.write_text(
            f'<html><body style="margin:0"><img src="file://{svg.resolve()}" width="{w}" height="{h}"></body></html>'
        )
        subprocess.run(
            [chrome, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--no-first-run", "--hide-scrollbars", f"--user-data-dir={tmp}/profile",
             f"--screenshot={png.resolve()}", f"--window-size={w},{h}", f"file://{page}"],
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120,
        )
    print(f"{png}: {w} x {h} px")
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) == 4 else 40.0))
