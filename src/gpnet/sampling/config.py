"""The sampling stage's config (saved next to every candidate file it produces)."""

from __future__ import annotations

import dataclasses

from gpnet.config import StageConfig, duration_text, require, require_non_negative, require_positive, size_text

PITCH_MODES = ("stratified", "uniform")
RAY_ENGINES = ("auto", "embree", "numpy")

# Upper bounds (what one object's candidates may cost on the reference machine: 2 CPU
# cores, ~23 GB of memory).  Measured there on a bundled mug: ~520 bytes of memory per
# candidate (candidates and their scores held at once) and ~2,500 contact pairs/s for the
# Ferrari-Canny score (sampling itself ~40,000 pairs/s).  The paper preset asks for 25,000
# pairs x 4 pitches = 100,000 candidates.
MAX_PAIRS = 1_000_000
MAX_PITCHES = 64
MAX_CANDIDATES = 4_000_000
MAX_ROUNDS = 1_000
BYTES_PER_CANDIDATE = 520
PAIRS_PER_SECOND = 2_500


def sampling_estimate(n_pairs: int, pitches: int) -> str:
    """"~M GB of memory and ~T hours" for ``n_pairs`` x ``pitches`` candidates (reference machine)."""
    return (f"~{size_text(n_pairs * pitches * BYTES_PER_CANDIDATE)} of memory and ~{duration_text(n_pairs / PAIRS_PER_SECOND)} "
            f"(Ferrari-Canny at ~{PAIRS_PER_SECOND:,} pairs/s)")


@dataclasses.dataclass(frozen=True)
class SamplingConfig(StageConfig):
    """Antipodal candidate sampling (seed appendix B).

    Attributes:
        n_pairs: contact pairs wanted per object (fewer if ``max_rounds`` runs out).
        pitches: K, pitches θ per pair (each pair gives a group of K candidates).
        pitch_mode: ``"stratified"``: θ_k = π (k + u_k) / K with u_k ~ U[0, 1), one per
            stratum of [0, π) (even coverage, still continuous); ``"uniform"``: i.i.d. U[0, π].
        friction: γ used for the cone of directions and the antipodal test; None means the
            object's own friction (0.5 when it has none).
        min_width, max_width: accepted contact distances (m); ``max_width`` None means the
            gripper's ``max_opening``.
        ground_margin: a pair is dropped when, even at its best pitch, the open gripper's
            finger pads would come closer than this to the support plane z = 0 (m).
        max_rounds: oversampling rounds before giving up on reaching ``n_pairs``.
        ray_engine: ``"auto"`` (embree when installed), ``"embree"`` or ``"numpy"``.
    """

    n_pairs: int = 1000
    pitches: int = 8
    pitch_mode: str = "stratified"
    friction: float | None = None
    min_width: float = 0.0
    max_width: float | None = None
    ground_margin: float = 0.002
    max_rounds: int = 30
    ray_engine: str = "auto"

    def validate(self) -> None:
        owner = "SamplingConfig"
        for name in ("n_pairs", "pitches", "max_rounds"):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value > 0, owner,
                    f"{name} must be a positive integer, got {value!r}")
        if self.n_pairs > MAX_PAIRS or self.pitches > MAX_PITCHES or self.n_pairs * self.pitches > MAX_CANDIDATES:
            require(False, owner, f"n_pairs={self.n_pairs:,} x pitches={self.pitches:,} = "
                    f"{self.n_pairs * self.pitches:,} candidates would need {sampling_estimate(self.n_pairs, self.pitches)}; "
                    f"the limit is {MAX_CANDIDATES:,} candidates (n_pairs <= {MAX_PAIRS:,}, pitches <= {MAX_PITCHES})")
        require(self.max_rounds <= MAX_ROUNDS, owner, f"max_rounds must be <= {MAX_ROUNDS:,}, got {self.max_rounds:,}")
        require(self.pitch_mode in PITCH_MODES, owner, f"pitch_mode must be one of {PITCH_MODES}, got {self.pitch_mode!r}")
        require(self.ray_engine in RAY_ENGINES, owner, f"ray_engine must be one of {RAY_ENGINES}, got {self.ray_engine!r}")
        if self.friction is not None:
            require_non_negative(owner, friction=self.friction)
        require_non_negative(owner, min_width=self.min_width, ground_margin=self.ground_margin)
        if self.max_width is not None:
            require_positive(owner, max_width=self.max_width)
            require(self.max_width > self.min_width, owner, "max_width must exceed min_width")
