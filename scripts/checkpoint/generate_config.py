"""The GenerateConfig of the shipped checkpoint's training data (written to the path given)."""
import sys
from gpnet.data.config import GenerateConfig
c = GenerateConfig(scenes_per_object=1, views_per_scene=8, seed=1)  # the shipped checkpoint's training data
c = c.replace(sampling=c.sampling.replace(n_pairs=100, pitches=4), views=c.views.replace(width=320, height=240))
open(sys.argv[1], "w").write(c.to_json())
