"""Hostile-user table: every hostile-input case, and of the second battery (section 6: output folders,
processes and signals, sizes), re-run against the installed ``rexfs``.

Each case prepares its inputs in a fresh temporary folder, runs the CLI (or a line of the API) in a
subprocess exactly as a user would, and records the exit code, the first line it printed (stderr
first) and the files it left in its output folder. The table says what each case must give
(``want``); a case whose result differs, or any "Traceback", makes the script exit 1.

    python scripts/attack_table.py                 # prints the table (and writes it to a temporary folder)
    python scripts/attack_table.py --out results   # the committed results/attack_table.md

Run it from a fresh clone after ``pip install ".[test]"``; it takes a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _outputs import output_dir

ROOT = Path(__file__).resolve().parents[1]
PRISM = ROOT / "configs" / "paper_prism3d_coarse.toml"
CASE1 = ROOT / "configs" / "example_case1.toml"
PY = sys.executable

SQUARE = "x,y,nx,ny\n" + "\n".join(f"{x},{y},{nx},{ny}" for x, y, nx, ny in [
    (1, 0, 1, 0), (1, 0.5, 1, 0), (-1, 0, -1, 0), (-1, -0.5, -1, 0), (0, 1, 0, 1), (0.5, 1, 0, 1),
    (0, -1, 0, -1), (-0.5, -1, 0, -1)]) + "\n"
BASE = """name = "square"
[candidates]
file = "c.csv"
[task]
vertices = [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]
[grasp]
fingers = 3
mu = 0.4
"""


def rexfs(*args) -> list[str]:
    return [PY, "-m", "rexfs.cli", *map(str, args)]


def write(d: Path, name: str, text) -> Path:
    p = d / name
    p.parent.mkdir(parents=True, exist_ok=True)
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


def square(d: Path, config: str = BASE, csv: str = SQUARE) -> Path:
    write(d, "c.csv", csv)
    return write(d, "case.toml", config)


_PRISM_RUN: list[Path] = []


def prism_run(d: Path) -> Path:
    """A copy of one certified prism run (n = 105, top 3), made once."""
    if not _PRISM_RUN:
        base = Path(tempfile.mkdtemp(prefix="rexfs-attack-prism-")) / "run"
        subprocess.run(rexfs("run", PRISM, "--out", base, "--top", 3, "--quiet"), check=True)
        _PRISM_RUN.append(base)
    shutil.copytree(_PRISM_RUN[0], d / "run")
    return d / "run"


def edit_json(path: Path, fn) -> None:
    obj = json.loads(path.read_text())
    fn(obj)
    path.write_text(json.dumps(obj))


# --------------------------------------------------------------------------------------------------
# the cases: (section, name, want, setup(d) -> argv or (argv, action)); want is an exit code, or a
# tuple of acceptable ones; "out" is the folder whose files the table lists


def c_verify_ok(d):
    return rexfs("verify", prism_run(d))


def c_first_vertex_only(d):
    r = prism_run(d)
    edit_json(r / "certificate.json", lambda c: c["incumbents"][0].__setitem__(
        "per_vertex", c["incumbents"][0]["per_vertex"][:1]))
    edit_json(r / "result.json", lambda x: (x.__setitem__("rho", 0.409), x["top"][0].__setitem__("rho", 0.409)))
    return rexfs("verify", r)


def c_fingers_second_best(d):
    r = prism_run(d)
    (r / "config.toml").write_text((r / "config.toml").read_text().replace("fingers = 3", "fingers = 2"))

    def second(x):
        x["rho"], x["contacts"], x["top"] = x["top"][1]["rho"], x["top"][1]["contacts"], x["top"][1:]
    edit_json(r / "result.json", second)
    return rexfs("verify", r)


def c_tolerance_raised(d):
    r = prism_run(d)
    edit_json(r / "certificate.json", lambda c: c.update(tolerance=0.2))
    edit_json(r / "result.json", lambda x: (x.__setitem__("rho", x["rho"] * 0.95),
                                            x["top"][0].__setitem__("rho", x["rho"])))
    return rexfs("verify", r)


def c_forged_infeasible(d):
    r = prism_run(d)
    edit_json(r / "certificate.json", lambda c: c.update(rho_cap=1e-9))
    edit_json(r / "result.json", lambda x: x.update(status="infeasible", rho=None, contacts=[], top=None))
    return rexfs("verify", r)


def c_rho_nan(d):
    r = prism_run(d)
    edit_json(r / "result.json", lambda x: x.update(rho=float("nan")))
    return rexfs("verify", r)


def c_problem_deleted(d):
    r = prism_run(d)
    edit_json(r / "result.json", lambda x: x.pop("problem"))
    return rexfs("verify", r)


PLANT = """
import csv, json, sys
from rexfs.problem.resolved import load_resolved, problem_digest
d = sys.argv[1]
with open(d + "/candidates.csv") as fh:
    rows = list(csv.DictReader(fh))
res = json.load(open(d + "/result.json"))
used = {c for t in res["top"] for c in t["contacts"]}
k = [i for i in range(len(rows)) if i not in used][0]
s = res["contacts"][0]
rows[k] = dict(rows[s], mu="5.0")
rows[k]["x"] = repr(float(rows[s]["x"]) + 1e-3)
with open(d + "/candidates.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
res["problem"]["digest"] = problem_digest(load_resolved(d).problem)
json.dump(res, open(d + "/result.json", "w"))
"""


def c_moved_candidate(d):
    """A better candidate planted (a contact's twin with mu = 5) and both digests recomputed."""
    r = prism_run(d)
    subprocess.run([PY, "-c", PLANT, str(r)], check=True)
    return rexfs("verify", r)


def c_cert_list(d):
    r = prism_run(d)
    (r / "certificate.json").write_text("[]")
    return rexfs("verify", r)


def c_cert_null(d):
    r = prism_run(d)
    (r / "certificate.json").write_text("null")
    return rexfs("verify", r)


def c_no_duals(d):
    r = prism_run(d)
    edit_json(r / "certificate.json", lambda c: c.update(duals=[]))
    return rexfs("verify", r)


def c_scaled_1e8(d):
    code = ("import numpy as np, rexfs; from rexfs import Candidates, GraspProblem, solve, wrench_set as ws; "
            "from rexfs.geometry import paper_case1; o,c=paper_case1(0.3); c=c.subset(np.arange(0,c.n,4)); "
            "p=GraspProblem(Candidates(c.points*1e-8,c.normals,c.mu), ws.paper_planar(o.measure,o.gamma), 3); "
            "a,b=solve(p,'fast'),solve(p,'exhaustive'); "
            "print(a.status, f'{a.rho:.6g}', b.status, f'{b.rho:.6g}', a.contacts==b.contacts)")
    return [PY, "-c", code]


def c_tol_10(d):
    return rexfs("run", square(d, BASE + "[search]\ntol = 10\n"), "--out", d / "out")


def c_inward_normals(d):
    flipped = "x,y,nx,ny\n" + "\n".join(
        ",".join(v if i < 2 else str(-float(v)) for i, v in enumerate(line.split(",")))
        for line in SQUARE.strip().splitlines()[1:]) + "\n"
    return rexfs("run", square(d, csv=flipped), "--out", d / "out")


def c_inward_declared(d):
    flipped = "x,y,nx,ny\n" + "\n".join(
        ",".join(v if i < 2 else str(-float(v)) for i, v in enumerate(line.split(",")))
        for line in SQUARE.strip().splitlines()[1:]) + "\n"
    cfg = BASE.replace('file = "c.csv"', 'file = "c.csv"\nnormals = "inward"')
    return rexfs("run", square(d, cfg, flipped), "--out", d / "out", "--quiet")


def c_zero_wrench(d):
    cfg = BASE.replace("vertices = [[0.1, 0.0, 0.02], [-0.1, 0.0, -0.02], [0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]",
                       "vertices = [[0.0, 0.0, 0.0]]")
    return rexfs("run", square(d, cfg), "--out", d / "out")


def c_latin1(d):
    return rexfs("run", write(d, "c.toml", 'name = "caf\xe9"\n'.encode("latin-1")), "--out", d / "out")


def c_binary(d):
    return rexfs("run", write(d, "c.toml", bytes(range(256))), "--out", d / "out")


def c_huge_vertex(d):
    return rexfs("run", square(d, BASE.replace("[0.1, 0.0, 0.02]", "[-1e300, 0.0, 0.02]")), "--out", d / "out")


def c_cone_edges(d):
    cfg = PRISM.read_text().replace("\nmu = 0.3\n", "\nmu = 0.3\ncone_edges = 100000000\n")
    return rexfs("run", write(d, "p.toml", cfg), "--out", d / "out")


def c_samples(d):
    return rexfs("run", write(d, "r.toml", 'job = "reach"\n[reach]\nsamples = 1e11\nbox_lower = [0.5, -0.3, 0.1]\n'
                                          'box_upper = [1.1, 0.3, 0.7]\n'), "--out", d / "out")


def c_out_is_file(d):
    write(d, "out", "a file")
    return rexfs("run", square(d), "--out", d / "out")


def c_out_under_file(d):
    write(d, "f", "a file")
    return rexfs("run", square(d), "--out", d / "f" / "out")


def c_out_readonly(d):
    (d / "ro").mkdir()
    os.chmod(d / "ro", 0o555)
    return rexfs("run", square(d), "--out", d / "ro" / "out")


def c_out_proc(d):
    return rexfs("run", square(d), "--out", "/proc/rexfs-out")


def c_out_sys(d):
    return rexfs("run", square(d), "--out", "/sys/rexfs-out")


def c_evaluate_out_file(d):
    write(d, "out", "a file")
    return rexfs("evaluate", square(d), "--contacts", "0,2,4", "--out", d / "out")


def c_sweep_out_file(d):
    square(d)
    write(d, "out", "a file")
    return rexfs("sweep", write(d, "s.sweep.toml", 'base = "case.toml"\n[grid]\n"grasp.mu" = [0.3, 0.5]\n'),
                 "--out", d / "out")


def c_dask_dead(d):
    return rexfs("run", square(d), "--dask", "tcp://127.0.0.1:9999", "--out", d / "out")


def c_dask_not_url(d):
    return rexfs("run", square(d), "--dask", "not a url", "--out", d / "out")


def _api(line):
    """One API call; an InputError / TypeError is the wanted refusal (printed), anything else a traceback."""
    return [PY, "-c", "import rexfs\nfrom rexfs.config.search import load_config\ntry:\n    " + line +
            "\nexcept (rexfs.InputError, TypeError) as e:\n    print('refused:', type(e).__name__, e)"]


def c_api_tol(d):
    return _api(f"rexfs.solve(load_config({str(CASE1)!r}).problem, tol=-1)")


def c_api_list(d):
    return _api("rexfs.GraspProblem([[0, 0]], None, 2)")


def c_api_none(d):
    return _api("rexfs.solve(None)")


def c_bom(d):
    return rexfs("run", square(d, csv="\ufeff" + SQUARE), "--out", d / "out", "--quiet")


def c_dup_header(d):
    return rexfs("run", square(d, csv=SQUARE.replace("x,y,nx,ny", "x,y,nx,ny,nx").replace(
        "\n1,0,1,0", "\n1,0,1,0,1")), "--out", d / "out")


def c_underscore(d):
    return rexfs("run", square(d, csv=SQUARE.replace("0.5,1,0,1", "1_0,1,0,1")), "--out", d / "out")


def c_label(d):
    csv = "x,y,nx,ny,label\n" + "\n".join(line + ",face" for line in SQUARE.strip().splitlines()[1:]) + "\n"
    return rexfs("run", square(d, csv=csv), "--out", d / "out")


def c_run_sweep_file(d):
    square(d)
    return rexfs("run", write(d, "s.sweep.toml", 'base = "case.toml"\n[grid]\n"grasp.mu" = [0.3]\n'),
                 "--out", d / "out")


def c_run_folder_with_sweeps(d):
    shutil.copytree(ROOT / "configs" / "paper", d / "paper")
    for f in (d / "paper").glob("*.toml"):
        if not f.name.endswith(".sweep.toml"):
            f.write_text(f.read_text().replace('method = "paper"', 'method = "fast"'))
    return rexfs("run", d / "paper", "--out", d / "out", "--quiet", "--jobs", 1)


def c_closure_mu0(d):
    cfg = (ROOT / "configs" / "closure" / "sphere_3_nonlinear.toml").read_text().replace("mu = 0.5", "mu = 0")
    return rexfs("run", write(d, "c.toml", cfg), "--out", d / "out")


def c_urdf_nan(d):
    urdf = ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
            '<parent link="a"/><child link="b"/><origin xyz="nan 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1"/></joint></robot>')
    write(d, "r.urdf", urdf)
    return rexfs("run", write(d, "r.toml", 'job = "reach"\n[robot]\nurdf = "r.urdf"\npalm_link = "b"\n'
                                           '[reach]\ntarget = [0.1, 0.0, 0.0]\n'), "--out", d / "out")


def c_report_missing(d):
    return rexfs("report", d / "nowhere")


def c_timeout_search(d):
    return rexfs("run", PRISM, "--method", "exhaustive", "--timeout", 3, "--out", d / "out", "--quiet")


def _signal_case(sig):
    def setup(d):
        return rexfs("run", PRISM, "--method", "exhaustive", "--out", d / "out", "--quiet"), ("signal", sig, 3.0)
    return setup


def c_timeout_closure(d):
    cfg = (ROOT / "configs" / "closure" / "cube_4_linearized.toml").read_text()
    return rexfs("run", write(d, "c.toml", cfg), "--timeout", 0.5, "--out", d / "out")


def c_timeout_reach(d):
    return rexfs("run", ROOT / "configs" / "robot" / "reach_map.toml", "--timeout", 2, "--out", d / "out")


def c_timeout_grasp(d):
    return rexfs("run", ROOT / "configs" / "robot" / "cylinder_grasp.toml", "--timeout", 0.5, "--out", d / "out")


def c_stale_certificate(d):
    cfg = square(d)
    subprocess.run(rexfs("run", cfg, "--out", d / "out", "--quiet"), check=True)
    return rexfs("run", cfg, "--method", "exhaustive", "--out", d / "out", "--quiet")


def c_grid_typo(d):
    square(d)
    return rexfs("sweep", write(d, "s.sweep.toml", 'base = "case.toml"\n[grid]\n"grasp.muu" = [0.3, 0.5]\n'),
                 "--out", d / "out")


def c_evil_name(d):
    square(d / "batch", BASE.replace('name = "square"', 'name = "../../evil"'))
    return rexfs("run", d / "batch", "--out", d / "out", "--jobs", 1)


def c_100k(d):
    code = ("import numpy as np; rng=np.random.default_rng(0); x=rng.normal(size=(100000,3)); "
            "x/=np.linalg.norm(x,axis=1,keepdims=True); np.savetxt('c.csv', np.hstack([x,x]), delimiter=',', "
            "header='x,y,z,nx,ny,nz', comments='')")
    subprocess.run([PY, "-c", code], cwd=d, check=True)
    write(d, "big.toml", '[candidates]\nfile = "c.csv"\n[task]\ntype = "gravity"\nweight = [0, 0, -1]\n'
                         '[grasp]\nfingers = 3\nmu = 0.5\n')
    return rexfs("run", d / "big.toml", "--timeout", 8, "--out", d / "out"), ("first_line_within", 2.0)


def c_ties(d):
    code = ("import json,subprocess,sys; outs=[]\n"
            f"for j in (1, 2):\n    subprocess.run([sys.executable,'-m','rexfs.cli','run',{str(ROOT / 'configs' / 'paper_prism3d.toml')!r},"
            "'--top','3','--quiet','--out',f'o{j}'], check=True)\n    outs.append([t['contacts'] for t in "
            "json.load(open(f'o{j}/result.json'))['top']])\nprint(outs[0], outs[0]==outs[1])")
    return [PY, "-c", code]


def c_verify_closure(d):
    subprocess.run(rexfs("run", ROOT / "configs" / "closure" / "sphere_3_nonlinear.toml", "--out", d / "cl",
                         "--quiet"), check=True)
    return rexfs("verify", d / "cl")


# -- second battery: outputs, processes and signals, sizes (each a class, not one file) --------------


def _check(code: str) -> list[str]:
    """A Python harness (``code`` with ``R`` the rexfs command, ``run`` its subprocess.run, ``d`` the
    case folder) that prints what it saw and exits 0 when every check held, 1 otherwise."""
    head = ("import json, os, signal, subprocess, sys, time\nfrom pathlib import Path\n"
            f"R = [{PY!r}, '-m', 'rexfs.cli']\nd = Path.cwd()\n"
            "def run(*a, **k):\n    return subprocess.run([*R, *map(str, a)], capture_output=True, text=True, **k)\n"
            "def hidden(f):\n    return sorted(p.name for p in Path(f).iterdir() if p.name.startswith('.') and "
            "('.tmp-' in p.name or '.old-' in p.name or 'rexfs-stop' in p.name))\n")
    return [PY, "-c", head + code]


def c_out_empty(d):
    return rexfs("run", square(d), "--out", "")


def c_out_symlink(d):
    cfg = square(d)
    return _check(f"assert run('run', {str(cfg)!r}, '--out', 'res', '--quiet').returncode == 0\n"
                  "os.symlink('res', 'link')\n"
                  f"p = run('run', {str(cfg)!r}, '--out', 'link', '--method', 'exhaustive', '--quiet')\n"
                  "left = hidden(d)\n"
                  "print('exit', p.returncode, 'link kept' if Path('link').is_symlink() else 'LINK REPLACED', "
                  "'staging left:', left or 'none', p.stderr.strip())\n"
                  "sys.exit(p.returncode or bool(left) or not Path('link').is_symlink())")


def c_report_under_file(d):
    subprocess.run(rexfs("run", square(d), "--out", d / "runs" / "a", "--quiet"), check=True)
    write(d, "f.txt", "a file")
    return rexfs("report", d / "runs", "--out", d / "f.txt" / "x")


def _read_only_mount(d: Path, command: str) -> list[str]:
    """``command`` on ``d / "ro"`` bind-mounted read-only (a private mount namespace: root ignores
    chmod), or, without unshare, with every os.replace into it failing with EROFS."""
    ro = d / "ro"
    if shutil.which("unshare") and subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0:
        return ["unshare", "-m", "sh", "-c", f"mount --bind {ro} {ro} && mount -o remount,bind,ro {ro} && "
                f"{PY} -m rexfs.cli {command}"]
    return _check("import errno\nreal = os.replace\n"
                  "def replace(a, b, *x, **k):\n    if str(Path(b).resolve()).startswith(str(d / 'ro')):\n"
                  "        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(a))\n    return real(a, b, *x, **k)\n"
                  "os.replace = replace\nimport shlex\nfrom rexfs.cli import main\n"
                  f"sys.exit(main(shlex.split({command!r})))")


def c_report_read_only(d):
    subprocess.run(rexfs("run", square(d), "--out", d / "ro" / "a", "--quiet"), check=True)
    return _read_only_mount(d, f"report {d / 'ro'}")


def c_simulate_read_only(d):
    subprocess.run(rexfs("run", PRISM, "--out", d / "ro" / "p", "--quiet"), check=True)
    return _read_only_mount(d, f"simulate {d / 'ro' / 'p'} --no-bisection")


def _prisms(d: Path, n: int = 3) -> list[Path]:
    return [write(d, f"{k}.toml", PRISM.read_text().replace('name = "paper_prism3d_coarse"', f'name = "{k}"'))
            for k in "abcdef"[:n]]


def c_kill9_jobs(d):
    cfgs = ", ".join(map(repr, map(str, _prisms(d))))
    return _check(f"p = subprocess.Popen([*R, 'run', {cfgs}, '--method', 'exhaustive', '--jobs', '2', '--out', "
                  "'o', '--quiet'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)\n"
                  "t0 = time.time()\n"
                  "while len(list(Path('o').glob('.*.tmp-*'))) < 2 and time.time() - t0 < 60:\n    time.sleep(0.05)\n"
                  "def kids(pid):\n    out = []\n    for q in Path('/proc').iterdir():\n        try:\n"
                  "            f = (q / 'stat').read_text().rsplit(')', 1)[1].split()\n        except (OSError, IndexError):\n"
                  "            continue\n        if f[1] == str(pid) and f[0] != 'Z':\n            out.append(int(q.name))\n"
                  "    return out\n"
                  "k = kids(p.pid)\np.kill()\np.wait()\ntime.sleep(2.0)\n"
                  "live = [c for c in k if Path(f'/proc/{c}').exists() and (Path(f'/proc/{c}/stat').read_text()"
                  ".rsplit(')', 1)[1].split()[0] != 'Z')]\n"
                  "print(f'{len(k)} children before kill -9, {len(live)} alive 2 s after; staging left:', "
                  "hidden('o') or 'none')\nsys.exit(bool(live) or bool(hidden('o')) or not k)")


def c_sigterm_sweep_jobs(d):
    write(d, "case.toml", PRISM.read_text().replace('method = "auto"', 'method = "exhaustive"'))
    sw = write(d, "s.sweep.toml", 'base = "case.toml"\n[grid]\n"grasp.mu" = [0.3, 0.35, 0.4]\n')
    return rexfs("sweep", sw, "--jobs", 2, "--out", d / "out", "--quiet"), ("signal", signal.SIGTERM, 4.0)


def c_sigterm_batch_jobs(d):
    return (rexfs("run", *_prisms(d), "--method", "exhaustive", "--jobs", 2, "--out", d / "out", "--quiet"),
            ("signal", signal.SIGTERM, 4.0))


def c_sigint_startup(d):
    return rexfs("run", PRISM, "--method", "exhaustive", "--out", d / "out"), ("signal", signal.SIGINT, 0.3)


MUSTARD = ROOT / "data" / "ycb" / "mustard_bottle.obj"


def c_sigint_dask_local(d):
    cfg = write(d, "m.toml", f'name = "m"\n[object]\ntype = "mesh"\nfile = "{MUSTARD}"\n[sampling]\n'
                             'method = "uniform"\ncount = 2000\nseed = 0\nmargin = 0.003\n[task]\ntype = "paper_box"\n'
                             '[grasp]\nfingers = 4\nmu = 0.5\n')
    return rexfs("run", cfg, "--dask-local", 2, "--out", d / "out"), ("signal", signal.SIGINT, 14.0)


def c_dask_local_1000(d):
    return rexfs("run", CASE1, "--dask-local", 1000, "--out", d / "out", "--quiet")


def c_jobs_100000(d):
    return rexfs("run", square(d), "--jobs", 100000, "--out", d / "out", "--quiet")


CUBE_OBJ = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv nan 1 1\n"
            "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\n"
            "f 4 1 5\nf 4 5 8\n")


def c_mesh_nan(d):
    write(d, "cube.obj", CUBE_OBJ)
    return rexfs("run", write(d, "c.toml", '[object]\ntype = "mesh"\nfile = "cube.obj"\n[sampling]\ncount = 30\n'
                                           '[task]\ntype = "gravity"\nweight = [0, 0, -1]\n[grasp]\nfingers = 3\n'
                                           'mu = 0.5\n'), "--out", d / "out")


def c_count_1e6(d):
    cfg = CASE1.read_text().replace('type = "paper_case1"', 'type = "paper_case1"\n[sampling]\ncount = 1000000')
    return rexfs("run", write(d, "big.toml", cfg), "--timeout", 20, "--out", d / "out")


def c_grid_1e6(d):
    square(d)
    keys = ["grasp.mu", "grasp.fingers", "search.tol", "search.top", "grasp.torsional_mu", "search.method"]
    grid = "\n".join(f'"{k}" = {list(range(1, 11))}' for k in keys)
    return rexfs("sweep", write(d, "s.sweep.toml", f'base = "case.toml"\n[grid]\n{grid}\n'), "--out", d / "out")


def c_rerun_sweep(d):
    square(d)
    sw = write(d, "s.sweep.toml", 'base = "case.toml"\n[grid]\n"grasp.mu" = [0.3, 0.4]\n')
    return _check(f"assert run('sweep', {str(sw)!r}, '--out', 'o', '--jobs', '1', '--quiet').returncode == 0\n"
                  f"p = run('sweep', {str(sw)!r}, '--out', 'o', '--jobs', '1', '--quiet')\n"
                  f"q = run('sweep', {str(sw)!r}, '--out', 'o', '--jobs', '1', '--quiet', '--rerun')\n"
                  "print(p.stderr.strip(), '| --rerun:', q.stderr.strip() or 'nothing skipped')\n"
                  "sys.exit(p.returncode or q.returncode or 'skipped 2 of 2' not in p.stderr or 'skipped' in q.stderr)")


CASES = [
    ("1 verify", "untampered prism run", 0, c_verify_ok),
    ("1 verify", "first vertex entry only, rho 0.409", 1, c_first_vertex_only),
    ("1 verify", "fingers edited, second best claimed", 1, c_fingers_second_best),
    ("1 verify", "rho -5 %, certificate tolerance 0.2", 1, c_tolerance_raised),
    ("1 verify", "forged infeasible, rho_cap 1e-9", 1, c_forged_infeasible),
    ("1 verify", "rho = NaN", 2, c_rho_nan),  # the strict JSON reader refuses the file: bad input (README)
    ("1 verify", "problem block deleted", 1, c_problem_deleted),
    ("1 verify", "better candidate planted, digests recomputed", 1, c_moved_candidate),
    ("1 verify", "certificate.json is a list", 1, c_cert_list),
    ("1 verify", "certificate.json is null", 1, c_cert_null),
    ("1 verify", "duals = [] (fails fast)", 1, c_no_duals),
    ("2 answers", "candidates x 1e-8: fast vs exhaustive", 0, c_scaled_1e8),
    ("2 answers", "tol = 10", 2, c_tol_10),
    ("2 answers", "inward normals in the CSV", 2, c_inward_normals),
    ("2 answers", "inward normals declared (normals = inward)", 0, c_inward_declared),
    ("2 answers", "W_R = {0}", 0, c_zero_wrench),
    ("3 no traceback", "config in latin-1", 2, c_latin1),
    ("3 no traceback", "binary config", 2, c_binary),
    ("3 no traceback", "vertex component -1e300", 2, c_huge_vertex),
    ("3 no traceback", "cone_edges = 1e8", 2, c_cone_edges),
    ("3 no traceback", "reach samples = 1e11", 2, c_samples),
    ("3 no traceback", "--out is a file", 2, c_out_is_file),
    ("3 no traceback", "--out under a file", 2, c_out_under_file),
    ("3 no traceback", "--out read-only", (2,) if os.geteuid() else (0, 2), c_out_readonly),
    ("3 no traceback", "--out under /proc", 2, c_out_proc),
    ("3 no traceback", "--out under /sys", 2, c_out_sys),
    ("3 no traceback", "evaluate --out on a file", 2, c_evaluate_out_file),
    ("3 no traceback", "sweep --out on a file", 2, c_sweep_out_file),
    ("3 no traceback", "--dask tcp://127.0.0.1:9999", 2, c_dask_dead),
    ("3 no traceback", "--dask 'not a url'", 2, c_dask_not_url),
    ("3 no traceback", "API solve(p, tol=-1)", 0, c_api_tol),
    ("3 no traceback", "API GraspProblem(list, ...)", 0, c_api_list),
    ("3 no traceback", "API solve(None)", 0, c_api_none),
    ("3 no traceback", "CSV with a UTF-8 BOM", 0, c_bom),
    ("3 no traceback", "CSV duplicated header column", 2, c_dup_header),
    ("3 no traceback", "CSV value 1_0", 2, c_underscore),
    ("3 no traceback", "CSV non-integer labels", 2, c_label),
    ("3 no traceback", "rexfs run x.sweep.toml", 2, c_run_sweep_file),
    ("3 no traceback", "rexfs run configs/paper/ (sweeps skipped)", 0, c_run_folder_with_sweeps),
    ("3 no traceback", "closure mu = 0", 2, c_closure_mu0),
    ("3 no traceback", "URDF with NaN origin", 2, c_urdf_nan),
    ("3 no traceback", "rexfs report on a missing folder", 2, c_report_missing),
    ("4 nothing lost", "--timeout 3 on a search", 4, c_timeout_search),
    ("4 nothing lost", "SIGINT during a search", 130, _signal_case(signal.SIGINT)),
    ("4 nothing lost", "SIGTERM during a search", 130, _signal_case(signal.SIGTERM)),
    ("4 nothing lost", "--timeout 0.5 on a closure job", 4, c_timeout_closure),
    ("4 nothing lost", "--timeout 2 on a reach map", 4, c_timeout_reach),
    ("4 nothing lost", "--timeout 0.5 on a grasp pipeline", 4, c_timeout_grasp),  # 2 s: it may finish
    ("4 nothing lost", "rerun into a folder with a certificate", 0, c_stale_certificate),
    ("4 nothing lost", "grid key grasp.muu", 2, c_grid_typo),
    ("4 nothing lost", "name = ../../evil", 2, c_evil_name),
    ("4 nothing lost", "100,000 candidates, --timeout 8", 4, c_100k),
    ("5 tools", "--top 3 ties, two runs", 0, c_ties),
    ("5 tools", "verify on a closure result", 2, c_verify_closure),
    ("6 battery 2", "--out ''", 2, c_out_empty),
    ("6 battery 2", "--out a symlink to a result folder", 0, c_out_symlink),
    ("6 battery 2", "report --out under a regular file", 2, c_report_under_file),
    ("6 battery 2", "report on a read-only file system", 2, c_report_read_only),
    ("6 battery 2", "simulate on a read-only file system", 2, c_simulate_read_only),
    ("6 battery 2", "kill -9 of run --jobs 2 (3 configs)", 0, c_kill9_jobs),
    ("6 battery 2", "SIGTERM of a sweep --jobs 2", 130, c_sigterm_sweep_jobs),
    ("6 battery 2", "SIGTERM of a batch --jobs 2", 130, c_sigterm_batch_jobs),
    ("6 battery 2", "SIGINT during start-up (0.3 s)", 130, c_sigint_startup),
    ("6 battery 2", "SIGINT of --dask-local 2", 130, c_sigint_dask_local),
    ("6 battery 2", "--dask-local 1000 (capped)", 0, c_dask_local_1000),
    ("6 battery 2", "--jobs 100000 (capped)", 0, c_jobs_100000),
    ("6 battery 2", "mesh with a NaN vertex", 2, c_mesh_nan),
    ("6 battery 2", "[sampling] count = 1e6, --timeout 20", 2, c_count_1e6),
    ("6 battery 2", "sweep grid of 10^6 points", 2, c_grid_1e6),
    ("6 battery 2", "rerun of a finished sweep, --rerun", 0, c_rerun_sweep),
]


def run_case(setup, d: Path) -> tuple[int, str, float]:
    spec = setup(d)
    argv, action = (spec, None) if isinstance(spec, list) else spec
    t0 = time.perf_counter()
    if action and action[0] == "signal":  # SIGINT as a terminal gives it (a background job's shell ignores it)
        proc = subprocess.Popen(argv, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        time.sleep(action[2])
        proc.send_signal(action[1])
        out, err = proc.communicate(timeout=120)
        code = proc.returncode
    else:
        proc = subprocess.Popen(argv, cwd=d, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first_at = None
        if action and action[0] == "first_line_within":
            line = proc.stderr.readline()
            first_at = time.perf_counter() - t0
            out, err = proc.communicate(timeout=600)
            err = line + err
        else:
            out, err = proc.communicate(timeout=600)
        code = proc.returncode
        if first_at is not None:
            err = f"(first line after {first_at:.1f} s{'' if first_at <= action[1] else ': TOO LATE'}) " + err
            code = code if first_at <= action[1] else -2
    text = (err.strip() + "\n" + out.strip()).strip()
    return code, text, time.perf_counter() - t0


def files_in(d: Path) -> str:
    outs = [p for p in (d / "out",) if p.exists()]  # run/ and cl/ are inputs the setup made
    if (d / "evil").exists() or (d.parent / "evil").exists():
        return "WROTE OUTSIDE THE OUTPUT ROOT"
    names = sorted(str(p.relative_to(d)) for o in outs for p in o.rglob("*") if p.is_file())
    if not names:
        return "none"
    return ", ".join(names[:6]) + (f" (+{len(names) - 6})" if len(names) > 6 else "")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for attack_table.md (default: a temporary folder; results: the committed one)")
    ap.add_argument("-k", help="only cases whose name contains this")
    args = ap.parse_args()
    out = output_dir("attack_table.py", args.out, ROOT / "results", canonical=args.k is None, settings="-k")
    rows, bad = [], 0
    for section, name, want, setup in CASES:
        if args.k and args.k not in name:
            continue
        with tempfile.TemporaryDirectory(prefix="rexfs-attack-") as tmp:
            d = Path(tmp)
            try:
                code, text, secs = run_case(setup, d)
            except Exception as e:  # the harness itself, not rexfs
                code, text, secs = -1, f"harness: {type(e).__name__}: {e}", 0.0
            files = files_in(d)
            for p in d.rglob("*"):  # read-only test folders must be removable
                if p.is_dir():
                    os.chmod(p, 0o755)
        ok_codes = want if isinstance(want, tuple) else (want,)
        ok = code in ok_codes and "Traceback" not in text and files != "WROTE OUTSIDE THE OUTPUT ROOT"
        if code == 2:
            ok = ok and files == "none"
        if name.startswith("API"):
            ok = ok and text.startswith("refused:")
        bad += not ok
        first = text.splitlines()[0][:110] if text else ""
        rows.append((section, name, "/".join(map(str, ok_codes)), code, "ok" if ok else "WRONG", first, files,
                     f"{secs:.1f}"))
        print(f"{'ok   ' if ok else 'WRONG'} {code:>4} {name}: {first}", flush=True)
    head = "| section | case | want | exit | verdict | first line | files written | s |\n|---|---|---|---|---|---|---|---|\n"
    table = head + "".join("| " + " | ".join(str(c).replace("|", "\\|") for c in r) + " |\n" for r in rows)
    print()
    print(table)
    print(f"{len(rows) - bad} passed, {bad} failed")
    if not bad:
        (out / "attack_table.md").write_text(
            "# Hostile inputs\n\n`python scripts/attack_table.py --out results`; want = the documented exit "
            "code (0 answer, 1 rejected / API exception, 2 bad input, 4 timeout, 130 interrupted).\n\n" + table)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
