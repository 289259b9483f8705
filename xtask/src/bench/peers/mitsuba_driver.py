"""Mitsuba 3 side of `cargo xtask bench peers` (xtask/src/bench/peers.rs runs it).

One process renders one image: it loads the scene that peers.rs described in JSON, times
Mitsuba's render call alone (kernel tracing, the kernel cache look-up and the launch, up to
dr.sync_thread(): the JIT compile itself is paid by the warm-up run, whose kernels the
on-disk cache keeps), writes the image, and prints one RESULT line. The whole process is
timed from outside. With --probes it first checks that Mitsuba's envmap emitter sends the
radiance ours does along the given directions (the texel-placement identity of
peers/mitsuba_map.rs), and exits non-zero if not: a speed ratio of different lights would be
meaningless.
"""

import argparse
import json
import sys
import time

T_START = time.perf_counter()


def parse_args():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("scene", help="scene description (JSON) written by peers.rs")
    p.add_argument("out", help="output image (.exr)")
    p.add_argument("--threads", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--probes", help="directions and our radiance: 'dx dy dz r g b tol' lines")
    return p.parse_args()


def scene_dict(mi, s):
    """The mi.load_dict dictionary of the JSON description `s`."""
    T = mi.ScalarTransform4f
    subject = s["subject"]
    if subject["type"] == "sphere":
        shape = {"type": "sphere", "center": subject["center"], "radius": subject["radius"]}
    else:
        # Flat shading, as ours shades a glTF mesh without normals.
        shape = {"type": "ply", "filename": subject["file"], "face_normals": True}

    def diffuse(a):
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": [a, a, a]}}

    shape["bsdf"] = diffuse(s["subject_albedo"])
    h = s["ground_half_size"]
    # Mitsuba's rectangle spans [-1, 1]^2 in z = 0 facing +Z; turned to face +Y.
    ground = {
        "type": "rectangle",
        "to_world": T().rotate([1, 0, 0], -90).scale([h, h, 1]),
        "bsdf": diffuse(s["ground_albedo"]),
    }
    n = s["size"]
    return {
        "type": "scene",
        "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 1},
        "sensor": {
            "type": "perspective",
            "fov": s["fov_y"],
            "fov_axis": "y",
            "to_world": T().look_at(origin=s["from"], target=s["to"], up=s["up"]),
            "sampler": {"type": "independent", "sample_count": s["spp"]},
            "film": {
                "type": "hdrfilm",
                "width": n,
                "height": n,
                "pixel_format": "rgb",
                "rfilter": {"type": "box"},
            },
        },
        "env": {"type": "envmap", "filename": s["env"]},
        "subject": shape,
        "ground": ground,
    }


def check_env(mi, dr, scene, path):
    """Mitsuba's envmap radiance along each probe direction against ours."""
    rows = [list(map(float, line.split())) for line in open(path) if line.strip()]
    d = mi.Vector3f([r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows])
    si = dr.zeros(mi.SurfaceInteraction3f, len(rows))
    si.wi = -d
    got = scene.environment().eval(si)
    got = [[float(v) for v in got[c]] for c in range(3)]
    worst = 0.0
    for k, r in enumerate(rows):
        for c in range(3):
            err = abs(got[c][k] - r[3 + c]) / r[6]
            if err > worst:
                worst = err
            if err > 1.0:
                sys.exit(
                    f"{path}: probe {k}, direction ({r[0]}, {r[1]}, {r[2]}): Mitsuba's envmap "
                    f"gives {[got[i][k] for i in range(3)]}, ours {r[3:6]} (tolerance {r[6]}): "
                    "the converted map does not send the same light (texel placement or "
                    "orientation changed in this Mitsuba version?)"
                )
    return worst


def main():
    args = parse_args()
    import drjit as dr
    import mitsuba as mi

    dr.set_thread_count(args.threads)
    mi.set_variant("llvm_ad_rgb")
    with open(args.scene) as f:
        spec = json.load(f)
    scene = mi.load_dict(scene_dict(mi, spec))
    loaded = time.perf_counter() - T_START
    worst = check_env(mi, dr, scene, args.probes) if args.probes else -1.0

    t0 = time.perf_counter()
    img = mi.render(scene, seed=args.seed, spp=spec["spp"])
    dr.eval(img)
    dr.sync_thread()
    render_s = time.perf_counter() - t0

    mi.Bitmap(img).write(args.out)
    print(
        f"RESULT render_s={render_s:.6f} load_s={loaded:.6f} probe_err={worst:.3g} "
        f"threads={dr.thread_count()} mitsuba={mi.__version__} drjit={dr.__version__}"
    )


if __name__ == "__main__":
    main()
