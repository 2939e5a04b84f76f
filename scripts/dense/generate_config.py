"""The GenerateConfig of the dense training set (written to the path given): 2 scenes per
object, 16 views per scene (320x240), 375 contact pairs x 4 pitches per scene (3,000 candidates
tried per object), MuJoCo engine, seed protocol.

    python scripts/dense/generate_config.py OUT.json [--scale-policy none] [--scenes 2] [--views 16]

``--scale-policy`` (ObjectConfig.scale_policy, default the seed's size rule "clamp"): the
method check (``scripts/method_check/``) keeps GPNet's meshes at their own size with "none"."""
import argparse

from gpnet.data.config import GenerateConfig
from gpnet.errors import ConfigError


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--scale-policy", default=None, help="ObjectConfig.scale_policy (default: the config's own)")
    ap.add_argument("--scenes", type=int, default=2, help="scenes per object (the friction-cone set: 1)")
    ap.add_argument("--views", type=int, default=16, help="views per scene (the friction-cone set: 4)")
    args = ap.parse_args()
    try:
        c = GenerateConfig(scenes_per_object=args.scenes, views_per_scene=args.views, seed=2, engine="mujoco")
        c = c.replace(sampling=c.sampling.replace(n_pairs=375, pitches=4), views=c.views.replace(width=320, height=240))
        if args.scale_policy is not None:
            c = c.replace(object=c.object.replace(scale_policy=args.scale_policy))
    except ConfigError as error:
        ap.error(str(error))
    with open(args.out, "w") as f:
        f.write(c.to_json())


if __name__ == "__main__":
    main()
