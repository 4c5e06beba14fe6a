"""Objects from targets: superclasses whose rectangles touch are one object (beyond the paper).

The paper's targets are superclasses (section 2.2.3): on a real pedestrian they are its
pieces (head, torso, each leg), each with its own identity, centroid and interest, and
attention hops between them and loses the person when a piece vanishes (measured on OpenCV's
``vtest.avi``, see the README). Grouping the superclasses whose rectangles, each grown by
``gap`` pixels, overlap (transitively) gives one target per object: the pieces' #pix summed,
density #pix-weighted (the same aggregation as Appendix A). ``gap = 0`` keeps the paper's
superclasses unchanged (``preset paper``).

**The object's centroid** (``object_centroid``). The #pix-weighted mean of the pieces
(``"mean"``, Appendix A's aggregation) can lie between them: on ``vtest.avi`` two people side
by side, or a person and the sign post beside it, made one object whose mean fell in the gap,
and most of the frames whose tracked centroid missed a person were such. By default
(``"member"``) the mean stands if it lies in one of the pieces' rectangles (a person's head,
torso and legs: the mean is on the torso), else the object's centroid is its largest piece's.
Over ``vtest.avi`` frames 0-399 (``otelo run --source "virtual:.../vtest.avi?scale=2" --frames
400``, OpenCV 5.1): centroid on a person 89.7 -> 92.2 % of the tracked frames (image centre on
one 85.4 -> 84.6 %, 4.5 reorientations a minute either way); scenarios A-D (25 frames/s, 60 s,
seed 1) unchanged. Over six renderings of that footage (scale 1.7-2.5, lens blur 0-1) the means
move 90.5 -> 91.3 % (centroid), 85.8 -> 85.8 % (centre), 5.25 -> 4.25 reorientations a minute,
and 75.8 -> 70.8 % tracked of the frames with people in view: at scale 2.5 the head idled
longer between walkers (62.7 -> 37.2 %). Always the largest piece's (``"largest"``) gave 94.0
%, 88.9 % and 3.0 reorientations a minute at scale 2, but took scenario D's lock-on from 89.0 to
84.7 % (a walker's largest piece changes from frame to frame, and the head follows it) and gave
B a second spurious reorientation.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .superclasses import Segments

__all__ = ["group_objects"]


def group_objects(seg: Segments, gap: float, *, centroid: str = "mean") -> Segments:
    """Merge the targets whose rectangles, grown by ``gap`` pixels, overlap.

    Parameters
    ----------
    seg : Segments
        Targets of one frame (:func:`tracker.superclasses.superclasses`).
    gap : float
        Largest gap (pixels) between two rectangles of one object; 0 or less returns ``seg``.
    centroid : {"mean", "member", "largest"}
        An object's centroid: its members' #pix-weighted mean; that mean if it lies in a
        member's rectangle, else the largest member's centroid; or always the largest
        member's (the first of equal ones; module docstring).

    Returns
    -------
    Segments
        One target per object, numbered by their first member; ``rect`` the union,
        ``npix`` the sum, ``density`` the #pix-weighted mean, ``centroid`` as asked,
        ``of_class`` mapped through.

    Notes
    -----
    Rectangles are ``(x0, y0, x1, y1)`` inclusive; two overlap after growing when
    ``x0_a - gap <= x1_b + gap`` and the same on the other three sides. Merging repeats on the
    merged rectangles until nothing changes, so the result does not depend on the order.
    """
    n = len(seg)
    if gap <= 0.0 or n < 2:
        return seg
    bounds = [seg.rect[i].astype(np.float64) for i in range(n)]
    members = [[i] for i in range(n)]
    merged = True
    while merged:
        merged = False
        for a in range(len(bounds)):
            for b in range(a + 1, len(bounds)):
                if _touch(bounds[a], bounds[b], gap):
                    bounds[a] = _union(np.vstack([bounds[a], bounds[b]]))
                    members[a] += members.pop(b)
                    bounds.pop(b)
                    merged = True
                    break
            if merged:
                break
    if len(members) == n:
        return _each_alone(seg)
    label = np.empty(n, np.int64)
    for mem in members:
        label[mem] = min(mem)
    objects = _aggregate(seg, label)
    if centroid != "mean":
        objects = _largest_centroids(seg, label, objects, always=centroid == "largest")
    return objects


def _largest_centroids(
    seg: Segments, label: np.ndarray, objects: Segments, *, always: bool
) -> Segments:
    """``objects`` with each centroid its largest member's, where the mean lies in no
    member's rectangle or ``always`` (``label``: each member's group, numbered by its first
    member, as :func:`_aggregate` numbers them)."""
    cent = objects.centroid.copy()
    for k, first in enumerate(sorted(set(label.tolist()))):
        mem = np.flatnonzero(label == first)
        x, y = cent[k]
        r = seg.rect[mem]
        on_a_member = ((r[:, 0] <= x) & (x <= r[:, 2]) & (r[:, 1] <= y) & (y <= r[:, 3])).any()
        if always or not on_a_member:
            cent[k] = seg.centroid[mem[np.argmax(seg.npix[mem])]]
    return replace(objects, centroid=cent)


def _each_alone(seg: Segments) -> Segments:
    """:func:`_aggregate` when every target is its own group (the usual case), without the
    grouping: each sum is ``0.0 +`` its one term, as ``np.bincount`` accumulates it."""
    w = seg.npix.astype(np.float64)
    cx = (0.0 + w * seg.centroid[:, 0]) / w
    cy = (0.0 + w * seg.centroid[:, 1]) / w
    return Segments(
        centroid=np.column_stack([cx, cy]),
        npix=w.astype(np.int64),
        density=(0.0 + w * seg.density) / w,
        rect=seg.rect.astype(np.int64),
        of_class=np.arange(len(seg))[seg.of_class],
    )


def _union(rects: np.ndarray) -> np.ndarray:
    return np.array([rects[:, 0].min(), rects[:, 1].min(), rects[:, 2].max(), rects[:, 3].max()])


def _touch(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    return bool(
        a[0] - gap <= b[2] + gap
        and b[0] - gap <= a[2] + gap
        and a[1] - gap <= b[3] + gap
        and b[1] - gap <= a[3] + gap
    )


def _aggregate(seg: Segments, label: np.ndarray) -> Segments:
    """Sums and #pix-weighted means per group, groups numbered by their first member."""
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    group = rank[inverse]
    count = order.size
    w = seg.npix.astype(np.float64)
    npix = np.bincount(group, weights=w, minlength=count)
    cx = np.bincount(group, weights=w * seg.centroid[:, 0], minlength=count) / npix
    cy = np.bincount(group, weights=w * seg.centroid[:, 1], minlength=count) / npix
    dens = np.bincount(group, weights=w * seg.density, minlength=count) / npix
    rect = np.empty((count, 4), np.int64)
    for k in range(count):
        r = seg.rect[group == k]
        rect[k] = (r[:, 0].min(), r[:, 1].min(), r[:, 2].max(), r[:, 3].max())
    return Segments(
        centroid=np.column_stack([cx, cy]),
        npix=npix.astype(np.int64),
        density=dens,
        rect=rect,
        of_class=group[seg.of_class],
    )
