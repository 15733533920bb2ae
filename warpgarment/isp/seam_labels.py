"""The canonical panels' boundary labels (the cut's step 4, :mod:`warpgarment.isp.canonical`):
a boundary between the front and the back is a seam named by where it lies on the body (side,
top above the arm and across the shoulder, inseam and outseam for trousers; ``_l`` at +x); a
free boundary keeps the source pattern's label where it has one, else is named by where its
loop lies (waist, hem, neck, cuff, armhole, a jacket's opening).
"""

from __future__ import annotations

import numpy as np

from ..pattern.pattern import FREE

ARM_REACH = 0.12
"""A free boundary loop of a top whose centre lies farther than this [m] along the arm from the
shoulder joint is a cuff; nearer, an armhole."""


def arm_axis(body) -> np.ndarray:
    """The left arm's bones in the front view, shoulder -> elbow -> wrist, (3, 2) (the
    canonical body is symmetric: the right arm is its mirror)."""
    from ..body.measure import joint_position

    return np.array([joint_position(body, f"{j}_l")[:2] for j in ("shoulder", "elbow",
                                                                    "wrist")])


def _above_arm(point2: np.ndarray, axis: np.ndarray) -> float:
    """How far [m] a front-view point lies above the arm's bones (negative below), measured
    across the nearest bone."""
    best, out = np.inf, 0.0
    for a, b in zip(axis[:-1], axis[1:]):
        d = b - a
        t = float(np.clip((point2 - a) @ d / (d @ d), 0.0, 1.0))
        dist = float(np.linalg.norm(point2 - (a + t * d)))
        if dist < best:
            up = np.array([-d[1], d[0]]) / np.linalg.norm(d)
            up = up if up[1] > 0 else -up
            best, out = dist, float((point2 - a) @ up)
    return out


def seam_label(category, mid3, m, arm) -> str:
    """The canonical seam label of a boundary between the front and the back at ``mid3`` (3,)."""
    x, y = float(mid3[0]), float(mid3[1])
    hand = "_l" if x >= 0 else "_r"
    ax = abs(x)
    if category == "trousers":
        d = np.asarray(m.leg_direction, float)
        hip_x = m.hip_girth / (2 * np.pi) * 0.5
        axis_x = hip_x + (y - m.hip_y) * d[0] / min(d[1], -1e-3)
        inner = y < m.crotch_y + 0.03 and ax < axis_x
        return ("inseam" if inner else "outseam") + hand
    if category in ("shirt", "jacket", "dress") and y > m.chest_y - 0.02:
        if ax < m.shoulder_x:
            if y > m.shoulder_y - 0.03:
                return "top" + hand
        elif _above_arm(np.array([ax, y]), arm) > 0:
            return "top" + hand
    return "side" + hand


def seam_kinds(category, faces, canon, free_label, rest, m, arm) -> dict:
    """The seam kind (``top``, ``side``, ``inseam``, ``outseam``) of every mesh edge between two
    canonical panels, (a, b) with a < b -> kind: the edges form chains from one free boundary to
    another, and a chain is named by the free boundaries it joins (a top's chain from the neck
    is its shoulder and sleeve top, one from the hem its side and underarm; a trouser chain
    from the waist is the outseam, one between the two hems the inseam). A chain that says
    neither is named by where its edges lie (:func:`seam_label`).

    A kind carries no hand (the caller adds ``_l`` / ``_r`` by the edge's side of x = 0), except
    a trouser inseam that runs from one leg's hem to the other's: its edges take the hand of
    the hem they lead to, the chain split at its highest vertex (the crotch), since a wide or
    flared leg's inner edge can hang across x = 0 (:func:`_inseam_hands`)."""
    owner = {}
    for f in range(len(faces)):
        for k in range(3):
            owner[(faces[f, k], faces[f, (k + 1) % 3])] = canon[f]
    cut = {(min(a, b), max(a, b)) for (a, b), c in owner.items()
           if (b, a) in owner and owner[(b, a)] != c}
    at, hems = {}, {}
    for (f, k), lab in free_label.items():
        for v in (faces[f, k], faces[f, (k + 1) % 3]):
            at.setdefault(v, set()).add(lab.split("_")[0])
            if lab in ("hem_l", "hem_r"):
                hems.setdefault(v, set()).add(lab[-2:])
    nbr = {}
    for a, b in cut:
        nbr.setdefault(a, []).append(b)
        nbr.setdefault(b, []).append(a)
    ends = [v for v, n in nbr.items() if len(n) != 2 or v in at]
    kinds, seen = {}, set()

    def name(chain_ends, edges):
        labs = set().union(*(at.get(v, set()) for v in chain_ends))
        if category == "trousers":
            if "waist" in labs:
                return "outseam"
            if "hem" in labs:
                return "inseam"
        elif category in ("shirt", "jacket", "dress"):
            if "neck" in labs:
                return "top"
            if "hem" in labs:
                return "side"
        else:
            return "side"
        mid = np.mean([(rest[a] + rest[b]) / 2 for a, b in edges], axis=0)
        return seam_label(category, mid, m, arm).rsplit("_", 1)[0]

    for start in ends + [v for v in nbr if v not in ends]:  # then closed chains
        for nxt in nbr[start]:
            e = (min(start, nxt), max(start, nxt))
            if e in seen:
                continue
            chain, prev, cur = [e], start, nxt
            seen.add(e)
            while cur not in ends and cur != start:
                step = [w for w in nbr[cur] if w != prev and (min(cur, w), max(cur, w))
                        not in seen]
                if not step:
                    break
                prev, cur = cur, step[0]
                chain.append((min(prev, cur), max(prev, cur)))
                seen.add(chain[-1])
            kind = name({start, cur}, chain)
            hands = _inseam_hands(chain, start, hems, rest) if (
                category == "trousers" and kind == "inseam") else None
            for i, edge in enumerate(chain):
                kinds[edge] = kind + hands[i] if hands else kind
    return kinds


def _inseam_hands(chain, start, hems, rest) -> list[str] | None:
    """The hand of each edge of an inseam chain (edges in order from vertex ``start``) by the
    hems its ends lie on (``hems``: vertex -> {"_l", "_r"}): between hems of opposite hands,
    the edges up to the chain's highest vertex take the start's hem's hand and the rest the
    other end's; where one hand alone is said, every edge takes it; None where neither end
    says (the caller's hand by x then stands)."""
    order = [start]
    for a, b in chain:
        order.append(b if a == order[-1] else a)
    ends = [hems.get(v, set()) for v in (order[0], order[-1])]
    said = [next(iter(h)) if len(h) == 1 else None for h in ends]
    if said[0] is None and said[1] is None:
        return None
    if said[0] is None or said[1] is None or said[0] == said[1]:
        return [said[0] or said[1]] * len(chain)
    top = int(np.argmax([rest[v, 1] for v in order]))
    return [said[0] if i < top else said[1] for i in range(len(chain))]


def free_labels(category, loops, src_labels, faces, rest, field_, m) -> dict:
    """The label of every free boundary edge (face, corner) -> label: the source's where it is
    one of FREE (not "open"), else by the loop's place on the body."""
    out = {}
    for loop in loops:
        pts = np.array([rest[faces[f, k]] for f, k in loop])
        centre = pts.mean(0)
        inherited = [src_labels[fk] for fk in loop]
        guess = _loop_label(category, loop, loops, rest, faces, centre, m)
        for fk, lab in zip(loop, inherited):
            a, b = rest[faces[fk[0], fk[1]]], rest[faces[fk[0], (fk[1] + 1) % 3]]
            mid = (a + b) / 2
            if lab in FREE and lab != "open":
                out[fk] = lab
            elif guess in ("hem", "neck") and category in ("shirt", "jacket", "dress"):
                # a top's body loop: the neck above the chest, the hem below; an open front's
                # one loop holds both and the opening between them
                d = b - a
                front = field_.value(mid[None])[0] > 0
                vertical = abs(d[1]) > 0.6 * np.linalg.norm(d)
                if category == "jacket" and front and vertical and mid[1] < m.neck_y - 0.06:
                    out[fk] = "opening_l" if mid[0] >= 0 else "opening_r"
                else:
                    out[fk] = "neck" if mid[1] > m.chest_y else "hem"
            else:
                out[fk] = guess
    return out


def _loop_label(category, loop, loops, rest, faces, centre, m) -> str:
    ys = [np.mean([rest[faces[f, k], 1] for f, k in lp]) for lp in loops]
    y = float(centre[1])
    hand = "_l" if centre[0] >= 0 else "_r"
    if category == "skirt":
        return "waist" if y >= max(ys) - 1e-9 else "hem"
    if category == "trousers":
        return "waist" if y >= max(ys) - 1e-9 else "hem" + hand
    if abs(centre[0]) < m.shoulder_x * 0.6:
        return "neck" if y > m.chest_y else "hem"
    d = np.asarray(m.arm_direction, float)
    reach = float((np.array([abs(centre[0]), y]) - [m.shoulder_x, m.shoulder_y]) @ d)
    return ("cuff" if reach > ARM_REACH else "armhole") + hand
