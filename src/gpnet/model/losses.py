"""Per-step sampling of proposals and grasps, and the GPNet loss (method §3).

One training step sees one view.  :func:`sample_step_targets` draws, from the view's
:class:`gpnet.data.labels.ViewTargets`:

* ``proposals_per_view`` (4000) (point, anchor) proposals, ``positive_fraction`` (½)
  antipodal positives (with replacement when there are fewer, as the original) and the
  rest negatives among pairs closer than ``pair_radius``.  Negatives come from the points
  that carry mapped GT (as the original) and, for ``unlabelled_negative_fraction`` of
  them, from points that carry none (so the classifier also sees surface where no
  annotated grasp starts);
* ``grasps_per_view`` (2000) mapped GT grasps for the grasp classifier, half successes
  and half failures when both exist.

With ``weight_repeats`` (not in the original), a draw that needs more examples than there
are takes each once with weight ``wanted / available`` instead of repeating random ones: the
same expected loss, less variance, and fewer rows to compute.

:func:`gpnet_loss` = BCE(antipodal) + BCE(grasp) + ``offset_weight``·L2(offset, positives)
+ ``angle_weight`` (0.01)·min over the ≤ 9 successful GT cos θ of (cos − ĉos)²
(+ ``decoded_weight``·BCE on the network's own decoded grasps, :func:`decoded_grasp_labels`,
when training asks for them; not in the original).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
import torch.nn.functional as F

from gpnet.data.labels import ViewTargets
from gpnet.model.proposals import proposal_pairs


@dataclasses.dataclass
class StepTargets:
    """Sampled training examples of one step (torch tensors on the model's device).

    Proposals (``Q``): prop_point ``(Q,)`` int64, prop_anchor ``(Q, 3)`` (m), prop_label ``(Q,)``
    float 0/1, prop_offset ``(Q, 3)`` target (a − c)/r (0 for negatives), prop_cos / prop_cos_mask
    ``(Q, 9)``, prop_weight ``(Q,)`` float (1, or the repeat weight).  Grasps (``R``): grasp_point ``(R,)``, grasp_centre ``(R, 3)`` (m), grasp_cos ``(R,)``,
    grasp_label ``(R,)`` float, grasp_weight ``(R,)`` (0 for the placeholder of a view without GT).
    """

    prop_point: torch.Tensor
    prop_anchor: torch.Tensor
    prop_label: torch.Tensor
    prop_offset: torch.Tensor
    prop_cos: torch.Tensor
    prop_cos_mask: torch.Tensor
    grasp_point: torch.Tensor
    grasp_centre: torch.Tensor
    grasp_cos: torch.Tensor
    grasp_label: torch.Tensor
    grasp_weight: torch.Tensor
    prop_weight: torch.Tensor | None = None

    def __post_init__(self):
        if self.prop_weight is None:
            self.prop_weight = torch.ones_like(self.prop_label)


def _choose(rng: np.random.Generator, n_items: int, n: int) -> np.ndarray:
    """``n`` indices into ``n_items``: without replacement when possible, else all + extras."""
    if n <= 0 or n_items <= 0:
        return np.zeros(0, dtype=np.int64)
    if n_items >= n:
        return rng.choice(n_items, n, replace=False)
    return np.concatenate([np.arange(n_items), rng.integers(0, n_items, n - n_items)])


def _choose_weighted(rng: np.random.Generator, n_items: int, n: int, weighted: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_choose` and per-index weights; with ``weighted`` and too few items, each item
    once with weight ``n / n_items`` (the expected multiplicity of :func:`_choose`)."""
    if weighted and 0 < n_items < n:
        return np.arange(n_items), np.full(n_items, n / n_items)
    pick = _choose(rng, n_items, n)
    return pick, np.ones(len(pick))


def _negative_pairs(points, anchors, contacts: np.ndarray, pair_radius: float, positive: np.ndarray,
                    n: int, rng, weighted: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` (point, anchor) pairs within ``pair_radius`` of ``contacts`` that are not positive
    (``positive (P·A,)`` bool, indexed by ``point · A + anchor``), and their weights."""
    if n <= 0 or len(contacts) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    pi, ai = proposal_pairs(points, anchors, torch.as_tensor(contacts, device=points.device), pair_radius)
    pi, ai = pi.cpu().numpy(), ai.cpu().numpy()
    free = ~positive[pi * anchors.shape[0] + ai]
    pi, ai = pi[free], ai[free]
    pick, w = _choose_weighted(rng, len(pi), n, weighted)
    return pi[pick], ai[pick], w


def sample_step_targets(points: torch.Tensor, anchors: torch.Tensor, targets: ViewTargets, rng: np.random.Generator,
                        proposals_per_view: int = 4000, positive_fraction: float = 0.5,
                        grasps_per_view: int = 2000, grasp_positive_fraction: float = 0.5,
                        unlabelled_negative_fraction: float = 0.25, pair_radius: float = 0.075,
                        weight_repeats: bool = False) -> StepTargets:
    """Draw one step's proposals and grasps (see the module docstring).

    Args:
        points: ``(P, 3)`` the view's cloud as the network sees it (m); anchors: ``(A, 3)``.
        targets: :func:`gpnet.data.labels.view_targets` of that cloud and those anchors.
        rng: the step's generator (the only randomness).
        weight_repeats: weight instead of repeat (module docstring).
    """
    dev = points.device
    n_anchor = anchors.shape[0]
    k = targets.pos_cos.shape[1]
    n_pos_avail = targets.num_positive_pairs
    n_pos = int(round(proposals_per_view * positive_fraction)) if n_pos_avail else 0
    pos, w_pos = _choose_weighted(rng, n_pos_avail, n_pos, weight_repeats)
    n_neg = proposals_per_view - n_pos
    labelled = np.unique(targets.grasp_point)
    unlabelled = np.setdiff1d(np.arange(points.shape[0]), labelled)
    n_unl = int(round(n_neg * unlabelled_negative_fraction)) if len(unlabelled) else 0
    if len(labelled) == 0:
        n_unl = n_neg
    positive = np.zeros(points.shape[0] * n_anchor, dtype=bool)     # a lookup table: cheaper than np.isin
    positive[targets.pos_point * n_anchor + targets.pos_anchor] = True
    neg_l = _negative_pairs(points, anchors, labelled, pair_radius, positive, n_neg - n_unl, rng, weight_repeats)
    neg_u = _negative_pairs(points, anchors, unlabelled, pair_radius, positive, n_unl, rng, weight_repeats)
    point = np.concatenate([targets.pos_point[pos], neg_l[0], neg_u[0]])
    anchor = np.concatenate([targets.pos_anchor[pos], neg_l[1], neg_u[1]])
    prop_weight = np.concatenate([w_pos, neg_l[2], neg_u[2]])
    n_neg_got = len(point) - len(pos)
    label = np.concatenate([np.ones(len(pos)), np.zeros(n_neg_got)])
    offset = np.concatenate([targets.pos_offset[pos], np.zeros((n_neg_got, 3))])
    cos = np.concatenate([targets.pos_cos[pos], np.zeros((n_neg_got, k))])
    cos_mask = np.concatenate([targets.pos_cos_mask[pos], np.zeros((n_neg_got, k), dtype=bool)])

    succ = np.nonzero(targets.grasp_success)[0]
    fail = np.nonzero(~targets.grasp_success)[0]
    if len(succ) and len(fail):
        n_s = int(round(grasps_per_view * grasp_positive_fraction))
        (ps, ws), (pf, wf) = (_choose_weighted(rng, len(succ), n_s, weight_repeats),
                              _choose_weighted(rng, len(fail), grasps_per_view - n_s, weight_repeats))
        rows, row_weight = np.concatenate([succ[ps], fail[pf]]), np.concatenate([ws, wf])
    else:
        both = succ if len(succ) else fail
        pick, row_weight = _choose_weighted(rng, len(both), grasps_per_view, weight_repeats)
        rows = both[pick]
    if len(rows):
        g_point, g_centre = targets.grasp_point[rows], targets.grasp_centre[rows]
        g_cos, g_label, g_weight = targets.grasp_cos[rows], targets.grasp_success[rows].astype(float), row_weight
    else:  # no GT grasp seen by this view: one placeholder of weight 0 keeps every head in the graph (DDP)
        g_point = point[:1] if len(point) else np.zeros(1, dtype=np.int64)
        g_centre = anchors[anchor[:1]].cpu().numpy().astype(np.float64) if len(anchor) else np.zeros((1, 3))
        g_cos, g_label, g_weight = np.zeros(1), np.zeros(1), np.zeros(1)

    f32 = dict(dtype=torch.float32, device=dev)
    return StepTargets(
        prop_point=torch.as_tensor(point, dtype=torch.long, device=dev),
        prop_anchor=anchors[torch.as_tensor(anchor, dtype=torch.long, device=dev)],
        prop_label=torch.as_tensor(label, **f32), prop_offset=torch.as_tensor(offset, **f32),
        prop_cos=torch.as_tensor(cos, **f32), prop_cos_mask=torch.as_tensor(cos_mask, device=dev),
        grasp_point=torch.as_tensor(g_point, dtype=torch.long, device=dev),
        grasp_centre=torch.as_tensor(g_centre, **f32), grasp_cos=torch.as_tensor(g_cos, **f32),
        grasp_label=torch.as_tensor(g_label, **f32), grasp_weight=torch.as_tensor(g_weight, **f32),
        prop_weight=torch.as_tensor(prop_weight, **f32),
    )


def closest_cos_error(cos_pred: torch.Tensor, cos_targets: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``(Q,)`` squared error to the closest valid target (inf where none is valid)."""
    err = (cos_pred[:, None] - cos_targets) ** 2
    return torch.where(mask, err, torch.full_like(err, float("inf"))).amin(1)


def decoded_grasp_labels(st: StepTargets, offsets: torch.Tensor, cos: torch.Tensor, anchor_radius: float,
                         centre_tolerance: float, cos_tolerance: float) -> torch.Tensor:
    """``(D,)`` float 0/1 labels of the grasps decoded from the first ``D`` proposals
    (antipodal positives: :func:`sample_step_targets` puts them first).

    A decoded grasp (contact ``p``, centre ``a − r·offset``, cos θ) is labelled a success
    when its centre is within ``centre_tolerance`` (m) of its proposal's target centre and
    its cos θ within ``cos_tolerance`` of one of that target's successful cos θ; every
    other decoded grasp is a failure.  This teaches the grasp classifier to reject the
    network's own bad decodes, which the annotated grasps alone never show it.
    """
    d = offsets.shape[0]
    a = st.prop_anchor[:d]
    target = a - anchor_radius * st.prop_offset[:d]
    centre = a - anchor_radius * offsets.detach()
    near = (centre - target).norm(dim=-1) < centre_tolerance
    err = closest_cos_error(cos.detach(), st.prop_cos[:d], st.prop_cos_mask[:d])   # inf when no success
    return (near & (err < cos_tolerance ** 2) & (st.prop_label[:d] > 0.5)).float()


OFFSET_LOSSES = ("mean", "original")


def _weighted_mean(values: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    return (values * weight).sum() / weight.sum().clamp(min=1e-12)


def gpnet_loss(antipodal_logits, offsets, cos, grasp_logits, st: StepTargets, offset_weight: float = 1.0,
               angle_weight: float = 0.01, decoded_labels: torch.Tensor | None = None,
               decoded_weight: float = 1.0, offset_loss: str = "mean") -> dict[str, torch.Tensor]:
    """The loss terms and their weighted ``total`` (every term a scalar tensor).

    Every proposal term is a mean weighted by ``st.prop_weight`` (all 1 without
    ``weight_repeats``).  ``offset_loss``: ``mean`` averages the squared offset error over
    the three components and all antipodal positives; ``original`` (the original code)
    sums it over the components and averages over the positives whose target group has a
    successful grasp.  With ``decoded_labels (D,)``, the last ``D`` grasp logits are the
    decoded grasps' (:meth:`gpnet.model.network.GPNet.forward` with ``decoded=D``) and add
    the ``decoded`` term (BCE, weight ``decoded_weight``); otherwise that term is 0.
    """
    n_decoded = 0 if decoded_labels is None else int(decoded_labels.shape[0])
    if n_decoded:
        grasp_logits, decoded_logits = grasp_logits[:-n_decoded], grasp_logits[-n_decoded:]
    pw = st.prop_weight
    anti = _weighted_mean(F.binary_cross_entropy_with_logits(antipodal_logits, st.prop_label, reduction="none"), pw)
    pos = st.prop_label > 0.5
    has_cos = pos & st.prop_cos_mask.any(1)
    zero = offsets.sum() * 0.0 + cos.sum() * 0.0  # keeps the regression head in the graph
    rows = has_cos if offset_loss == "original" else pos
    if rows.any():
        err = (offsets[rows] - st.prop_offset[rows]).square()
        err = err.sum(-1) if offset_loss == "original" else err.mean(-1)
        offset = _weighted_mean(err, pw[rows]) + zero
    else:
        offset = zero
    if has_cos.any():
        angle = _weighted_mean(closest_cos_error(cos[has_cos], st.prop_cos[has_cos], st.prop_cos_mask[has_cos]),
                               pw[has_cos]) + zero
    else:
        angle = zero
    w = st.grasp_weight
    grasp = (F.binary_cross_entropy_with_logits(grasp_logits, st.grasp_label, reduction="none") * w).sum() \
        / w.sum().clamp(min=1.0)
    if n_decoded:
        decoded = F.binary_cross_entropy_with_logits(decoded_logits, decoded_labels)
    else:
        decoded = grasp_logits.sum() * 0.0
    total = anti + grasp + offset_weight * offset + angle_weight * angle + decoded_weight * decoded
    return {"total": total, "antipodal": anti, "grasp": grasp, "offset": offset, "angle": angle, "decoded": decoded}
