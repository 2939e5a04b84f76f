"""Small dataset-factory configs for the tests that run the factory end to end."""

from __future__ import annotations

from gpnet.data.config import GenerateConfig


def small_generate_config(*, views: int = 1, pairs: int = 12, pitches: int = 2,
                          size: tuple[int, int] | None = (32, 24), **fields) -> GenerateConfig:
    """A one-scene :class:`GenerateConfig` that runs in seconds per object.

    Args:
        views: views rendered per scene.
        pairs: contact pairs sampled per scene (``SamplingConfig.n_pairs``).
        pitches: pitches per contact pair (``SamplingConfig.pitches``).
        size: ``(width, height)`` of each view in pixels; None keeps :class:`ViewConfig`'s
            (what ``gpnet generate`` uses when its config comes from flags).
        fields: further :class:`GenerateConfig` fields (seed, engine, gripper, object, ...).
    """
    config = GenerateConfig(scenes_per_object=1, views_per_scene=views, **fields)
    config = config.replace(sampling=config.sampling.replace(n_pairs=pairs, pitches=pitches))
    if size is not None:
        config = config.replace(views=config.views.replace(width=size[0], height=size[1]))
    return config
