"""Where the scripts in ``scripts/`` write, one policy for all of them (README, "Scripts and results").

* Without ``--out`` a script writes into a new temporary folder and says where: running a script
  never touches the repository.
* The committed results (``results/...``; for ``make_robot_urdf.py`` the built-in URDF) are
  replaced only by the command the README names next to them, which passes ``--out`` with that
  folder explicitly; the same script with other settings (``--quick``, fewer seeds, another
  method, ...) is refused there (exit 2), as is any script writing into a part of ``results/``
  that is not its own.
* A script whose run fails (a crashed measurement, a mismatch between methods, a contradiction, a
  failed run) exits 1 and writes no table.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from rexfs.exit_codes import BAD_INPUT, FAILED

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def fail(script: str, message: str, code: int = FAILED):
    """Print ``<script>: error: <message>`` on stderr and exit with ``code``."""
    print(f"{script}: error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(code)


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def output_dir(script: str, out: str | None, committed: Path, canonical: bool, settings: str = "") -> Path:
    """The folder ``script`` writes into. ``out``: the ``--out`` argument (``None``: a new
    temporary folder, printed); ``committed``: the folder of this script's committed outputs;
    ``canonical``: whether the settings are those of the README's command for them (``settings``
    describes the ones that differ, for the refusal). Refuses (exit 2) a folder inside
    ``results/`` or ``committed`` unless it is ``committed`` itself with canonical settings."""
    if out is None:
        path = Path(tempfile.mkdtemp(prefix=f"rexfs-{Path(script).stem}-"))
        print(f"{script}: writing into {path} (the committed results are in {committed.relative_to(ROOT)})",
              file=sys.stderr, flush=True)
        return path
    path = Path(out).resolve()
    guarded = _inside(path, RESULTS.resolve()) or _inside(path, committed.resolve())
    if guarded and path != committed.resolve():
        fail(script, f"--out {out}: this script's committed results are in {committed.relative_to(ROOT)}; "
                     "it writes nowhere else under results/", BAD_INPUT)
    if guarded and not canonical:
        fail(script, f"--out {out}: {committed.relative_to(ROOT)} holds the results of the README's command; "
                     f"these settings ({settings or 'not the README command'}) write elsewhere: "
                     "give another --out or none (a temporary folder)", BAD_INPUT)
    if path.exists() and not path.is_dir():
        fail(script, f"--out {out}: exists and is not a folder", BAD_INPUT)
    path.mkdir(parents=True, exist_ok=True)
    return path
