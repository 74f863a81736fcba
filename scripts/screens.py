"""Screenshots of the interactive views (``view.html``) in headless chromium: a 3D search (top 3), a 2D
search, a closure, a reach, the grasp pipeline and a MuJoCo check (``physics.html``), taken by the browser
tests ``tests/viz/test_views.py`` and ``tests/viz/test_physics_view.py`` (which also check each page; the
grasp view only runs here, 18 s).

Usage: python scripts/screens.py --out results/screens   # the committed results/screens/*.png
       python scripts/screens.py                         # into a temporary folder
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

from _outputs import RESULTS, ROOT, output_dir


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="folder for the PNGs (default: a new temporary folder)")
    args = ap.parse_args(argv)
    out = output_dir("screens.py", args.out, RESULTS / "screens", canonical=True)
    tests = [str(ROOT / "tests" / "viz" / f) for f in ("test_views.py", "test_physics_view.py")]
    done = subprocess.run([sys.executable, "-m", "pytest", "-n", "0", "-q", "-p", "no:cacheprovider", *tests],
                          cwd=ROOT, env={**os.environ, "REXFS_SCREENS": str(out)})
    print(f"screens.py: {', '.join(sorted(p.name for p in out.glob('*.png')))} in {out}")
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
