"""Pictures of sewing patterns: panels side by side, each segment coloured by its seam label."""

from __future__ import annotations

import cv2
import numpy as np

from .pattern import FREE, Pattern


def _color(label: str, palette: dict) -> tuple[int, int, int]:
    if label in FREE:
        return (120, 120, 120)
    if label not in palette:
        hue = (len(palette) * 47) % 180
        rgb = cv2.cvtColor(np.uint8([[[hue, 220, 210]]]), cv2.COLOR_HSV2RGB)[0, 0]
        palette[label] = tuple(int(c) for c in rgb)
    return palette[label]


def draw_pattern(pattern: Pattern, *, height: int = 420) -> np.ndarray:
    """RGB image of the panels (front ones first), seams coloured by label, free edges grey,
    with a legend of the seam labels."""
    panels = pattern.panels
    lo = np.min([p.outline.min(0) for p in panels], 0)
    hi = np.max([p.outline.max(0) for p in panels], 0)
    span = hi - lo
    if not pattern.front_view:  # panels in their own frames: each from its own corner
        span = np.max([p.outline.max(0) - p.outline.min(0) for p in panels], 0)
        scale = min((height - 60) / span[1], 260 / span[0])
        widths = [int((p.outline[:, 0].max() - p.outline[:, 0].min()) * scale) + 30
                  for p in panels]
        origins = [p.outline.min(0) for p in panels]
    else:  # one frame: the panels' heights line up
        scale = (height - 60) / span[1]
        widths = [int(span[0] * scale) + 30] * len(panels)
        origins = [lo] * len(panels)
    left = np.concatenate([[0], np.cumsum(widths)])
    img = np.full((height, int(left[-1]) + 170, 3), 255, np.uint8)
    palette: dict = {}
    for k, p in enumerate(panels):
        px = (p.outline - origins[k]) * scale
        px[:, 1] = height - 30 - px[:, 1]
        px[:, 0] += 15 + left[k]
        cv2.fillPoly(img, [np.round(px).astype(np.int32)], (235, 240, 250))
        for i, label in enumerate(p.labels):
            a, b = px[i], px[(i + 1) % len(px)]
            cv2.line(img, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)),
                     _color(label, palette), 3, cv2.LINE_AA)
        cv2.putText(img, p.name, (int(px[:, 0].min()), 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55,
                    (30, 30, 30), 1, cv2.LINE_AA)
    x0 = int(left[-1]) + 10
    for j, (label, col) in enumerate(sorted(palette.items())):
        y = 40 + 22 * j
        cv2.line(img, (x0, y), (x0 + 25, y), col, 3, cv2.LINE_AA)
        cv2.putText(img, label, (x0 + 32, y + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30),
                    1, cv2.LINE_AA)
    y = 40 + 22 * len(palette)
    cv2.line(img, (x0, y), (x0 + 25, y), (120, 120, 120), 3, cv2.LINE_AA)
    cv2.putText(img, "open edge", (x0 + 32, y + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30),
                1, cv2.LINE_AA)
    cv2.putText(img, f"{pattern.category}, seed {pattern.seed}" if pattern.front_view
                else f"{pattern.category}, {len(panels)} panels", (10, height - 8),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1, cv2.LINE_AA)
    return img
