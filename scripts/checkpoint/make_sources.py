"""Training objects for the shipped checkpoint: bundled synthetic objects (seed 1, disjoint
from the seed-0 bundled set used for evaluation) and pybullet_data's random_urdfs meshes."""
import shutil, sys
from pathlib import Path
from gpnet.objects.bundled import bundled_objects
from gpnet.objects.pybullet_data import pybullet_meshes

out = Path(sys.argv[1]); n_synth = int(sys.argv[2]); n_pb = int(sys.argv[3])
bundled_objects(out, count=n_synth, seed=1)
for object_id, path in pybullet_meshes("random_urdfs", n_pb):
    shutil.copyfile(path, out / f"{object_id}.obj")
print(len(list(out.glob("*.obj"))), "sources in", out)
