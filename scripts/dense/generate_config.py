"""The GenerateConfig of the dense training set (written to the path given): 2 scenes per
object, 16 views per scene (320x240), 375 contact pairs x 4 pitches per scene (3,000 candidates
tried per object), MuJoCo engine, seed protocol."""
import sys

from gpnet.data.config import GenerateConfig

c = GenerateConfig(scenes_per_object=2, views_per_scene=16, seed=2, engine="mujoco")
c = c.replace(sampling=c.sampling.replace(n_pairs=375, pitches=4), views=c.views.replace(width=320, height=240))
open(sys.argv[1], "w").write(c.to_json())
