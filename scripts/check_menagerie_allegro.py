"""The joint mapping of ``rexfs export --format dexgraspbench`` (rexfs.robots.export) checked by
forward kinematics: the example-robot-data Allegro right hand (its URDF, our FK) against the MuJoCo
Menagerie's ``wonik_allegro/right_hand.xml`` (MuJoCo's FK), at random joint angles within both
models' limits: each fingertip's position in the palm frame, mapped joint by joint
(:data:`rexfs.robots.export.MENAGERIE_ALLEGRO`). The Menagerie file is not in this repository
(BSD-2-Clause, github.com/google-deepmind/mujoco_menagerie): pass its path.

    python scripts/check_menagerie_allegro.py --mjcf PATH/wonik_allegro/right_hand.xml

A fingertip is the tip link's origin in the URDF and, in the MJCF, the tip body's site or, without
one, the point of its geoms furthest along its z axis (the tip's visual mesh origin). Prints the
largest distance over the samples; exits 1 above 1 mm.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from rexfs.robots.chain import load_urdf
from rexfs.robots.export import MENAGERIE_ALLEGRO
from rexfs.robots.models import MODELS, model_urdf

TIPS = {"link_3.0_tip": "ff_tip", "link_7.0_tip": "mf_tip", "link_11.0_tip": "rf_tip", "link_15.0_tip": "th_tip"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mjcf", required=True, help="the Menagerie's wonik_allegro/right_hand.xml")
    ap.add_argument("--samples", type=int, default=200)
    args = ap.parse_args(argv)
    import mujoco

    try:
        spec = mujoco.MjSpec.from_file(args.mjcf)
        for m in list(spec.meshes):  # the kinematics only: no mesh files needed
            spec.delete(m)
        for b in spec.bodies:
            for g in list(b.geoms):
                if g.type == mujoco.mjtGeom.mjGEOM_MESH:
                    g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [0.001, 0, 0]
        model = spec.compile()
    except ValueError as e:
        print(f"check_menagerie_allegro.py: error: {args.mjcf}: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    data = mujoco.MjData(model)
    chain = load_urdf(model_urdf(MODELS["allegro_right"]))
    rng = np.random.default_rng(0)
    palm = model.body("palm").id
    worst = 0.0
    for _ in range(args.samples):
        angles = {}
        for urdf_name, mj_name in MENAGERIE_ALLEGRO.items():
            j, jid = chain.joint(urdf_name), model.joint(mj_name).id
            lo, hi = max(j.lower, model.jnt_range[jid][0]), min(j.upper, model.jnt_range[jid][1])
            angles[urdf_name] = rng.uniform(lo, hi)
            data.qpos[model.jnt_qposadr[jid]] = angles[urdf_name]
        mujoco.mj_kinematics(model, data)
        poses = chain.fk(angles)
        Rp, pp = poses["palm_link"]
        Rm, pm = data.xmat[palm].reshape(3, 3), data.xpos[palm]
        for link, body in TIPS.items():
            ours = Rp.T @ (poses[link][1] - pp)
            b = model.body(body).id
            sites = [s for s in range(model.nsite) if model.site_bodyid[s] == b]
            if sites:
                x = data.site_xpos[sites[0]]
            else:
                offset = max(model.geom_pos[g][2] for g in range(model.ngeom) if model.geom_bodyid[g] == b)
                x = data.xpos[b] + data.xmat[b].reshape(3, 3) @ np.array([0.0, 0.0, offset])
            worst = max(worst, float(np.linalg.norm(Rm.T @ (x - pm) - ours)))
    print(f"largest fingertip distance over {args.samples} random postures: {worst * 1e3:.4f} mm")
    return 0 if worst <= 1e-3 else 1


if __name__ == "__main__":
    sys.exit(main())
