"""The outline of a top's half panel (shirt, jacket, dress): the hem, the side, the sleeve
built around the arm's axis, the shoulder and the neckline, in pattern space [m] as seen from
the front of the body (x to the body's left, y up)."""

from __future__ import annotations

import numpy as np

from ..body.measure import Measurements


def _sleeve(m: Measurements, joint, up, direction, clearance: float, side_x: float, side,
            sleeve: float, room: float, bell: float):
    """A sleeve's armpit, cuff bottom and cuff top, and the side points moved in to meet it."""
    # the sleeve is a band of width 2 clearance along the arm: the underarm line runs parallel
    # to the top line, and the armpit is where it meets the side seam; ``room`` moves the
    # underarm line away from the arm (a looser sleeve and a lower armhole) or towards it (a
    # close sleeve), ``bell`` tilts it down towards the cuff (a tangent)
    below = joint - (clearance + room) * up
    armpit = below + (side_x - below[0]) / direction[0] * direction
    lowest = m.chest_y - 0.04 - max(room, 0.0) / direction[0]  # (room's own drop allowed)
    if armpit[1] < lowest:  # wide bodies: keep the armpit at chest height
        armpit = below + (lowest - below[1]) / direction[1] * direction
    length = sleeve * (m.arm_length + 0.04)
    cuff_top = joint + clearance * up + length * direction
    reach = float(np.dot(cuff_top - armpit, direction))
    if reach < 0.05:  # a short sleeve still passes the armpit
        cuff_top = cuff_top + (0.05 - reach) * direction
        reach = 0.05
    underarm = direction - bell * up
    cuff_bottom = armpit + reach * underarm
    underarm = underarm / np.linalg.norm(underarm) if bell else direction
    # the side seam meets the sleeve's underarm line at 35 degrees or more (a sharper armpit
    # cannot be meshed), so that with a short body or a wide ease the sleeve never crosses the
    # hem or the hips: side points are moved in to the line through the armpit at that angle
    # below the underarm line (at most, to the body's own width plus 1 cm)
    a = np.radians(-35.0)
    limit = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ underarm
    outward = np.array([-limit[1], limit[0]])
    outward = outward if outward[0] > 0 else -outward
    moved = list(side)
    for k, p in enumerate(side):
        if p[1] < armpit[1]:
            over = float(np.dot(p - armpit, outward))
            if over > 0:
                body_half = (m.hip_girth if p[1] < m.waist_y else m.chest_girth) / 4 + 0.01
                moved[k] = np.array([max(p[0] - over / outward[0], min(p[0], body_half)),
                                     p[1]])
    return armpit, cuff_bottom, cuff_top, moved


def _clear_of_sides(side, armpit, cuff_bottom, gap: float) -> bool:
    """Whether the underarm line from ``armpit`` to ``cuff_bottom`` passes every side point at
    its height (below the armpit, above the cuff) at least ``gap`` [m] farther out."""
    drop = armpit[1] - cuff_bottom[1]
    for p in side:
        if cuff_bottom[1] <= p[1] < armpit[1] - 1e-9:
            t = (armpit[1] - p[1]) / drop
            if armpit[0] + t * (cuff_bottom[0] - armpit[0]) < p[0] + gap:
                return False
    return True


def top_half(m: Measurements, d: dict, neck_depth: float, hem_half: float, hem_y: float,
              waist=None):
    """+x half of a shirt/jacket/dress panel: hem, side, sleeve, shoulder, neckline."""
    ease = d["ease"]
    side_x = m.chest_girth / 4 + ease / 4
    armpit = np.array([side_x, m.chest_y + 0.02])
    neck_x = m.neck_girth / (2 * np.pi) + 0.025 + d.get("neck_width", 0.0)
    neck = np.array([neck_x, m.neck_y + 0.01])
    direction = np.asarray(m.arm_direction)
    up = np.array([-direction[1], direction[0]])
    up = up if up[1] > 0 else -up
    # the sleeve is built around the arm's axis with clearance on both sides
    arm_radius = m.arm_girth / (2 * np.pi)
    clearance = arm_radius + 0.03 + ease / 8
    joint = np.array([m.shoulder_x, m.shoulder_y])
    shoulder = joint + clearance * up
    side = [np.array([hem_half, hem_y])]
    if waist is not None:  # a dress: flared skirt up to the hips and the waist
        side += [np.array(waist[0], float), np.array(waist[1], float)]
    sleeve = d.get("sleeve", 0.0)
    upper = []
    if sleeve > 0.08:
        # a loose or belled sleeve whose underarm line would pass the hem (or a dress's hips)
        # less than 4 cm farther out is made less so: its room and bell halved, or left out
        room, bell = d.get("sleeve_room", 0.0), d.get("bell", 0.0)
        for scale in (1.0, 0.5, 0.0) if room or bell else (0.0,):
            armpit, cuff_bottom, cuff_top, moved = _sleeve(
                m, joint, up, direction, clearance, side_x, side, sleeve, scale * room,
                scale * bell)
            if scale == 0.0 or _clear_of_sides(moved, armpit, cuff_bottom, 0.04):
                break
        side = moved
        upper += [(armpit, "side_l"), (cuff_bottom, "side_l"), (cuff_top, "cuff_l"),
                  (shoulder, "top_l")]
    else:
        upper += [(armpit, "side_l"), (shoulder - [0.03, 0.0], "armhole_l")]
    pts, labs = [np.array([0.0, hem_y]), side[0]], ["hem"]
    for p in side[1:]:
        pts.append(p)
        labs.append("side_l")
    for p, lab in upper:
        pts.append(p)
        labs.append(lab)
    pts.append(neck)
    labs.append("top_l")
    # the neckline from the neck point down to the centre: a quarter ellipse, or towards a V
    # (``vee``: the straight line's share)
    t = np.linspace(0.0, np.pi / 2, 7)[1:]
    arc = np.stack([neck[0] * np.cos(t), neck[1] - neck_depth * np.sin(t)], 1)
    vee = d.get("vee", 0.0)
    if vee > 0.0:
        s = t / (np.pi / 2)
        line = np.stack([neck[0] * (1 - s), neck[1] - neck_depth * s], 1)
        arc = (1 - vee) * arc + vee * line
    arc[-1, 0] = 0.0
    pts += list(arc)
    labs += ["neck"] * len(arc)
    return pts, labs
