"""The fitter's settings as data: one :class:`StageSettings` per stage, the settling's
:class:`SettleSettings`, all of it in one :class:`FitSettings`; the per-category overrides
(:data:`CATEGORY_OVERRIDES`), resolved once where a fit starts (:meth:`FitSettings.for_category`);
and the ``NAME=VALUE`` form in which a user sets any field (``warpgarment fit/eval --set``).

Every override (the table's and a user's) names a field by its dotted path: ``stage_b.lr``,
``stage_a.visibility``, ``stage_b.weights.crush``, ``settle.frames``, ``clearance``. A user's
overrides are applied after the category's, so a value given outright holds for every category.
The measurements behind each default and override are in docs/FIT.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..deform.predict import CLEARANCE

WEIGHT_TERMS = ("cd", "normal", "occupancy", "anchor", "crush", "contact", "strain", "bend",
                "gravity", "collision")
"""The loss terms a stage may weigh (:func:`warpgarment.fit.energies.Problem.terms`)."""
VISIBILITY = ("two_layers", "front")
"""Which faces the image terms see (:attr:`StageSettings.visibility`)."""
STAGE_B_STARTS = ("finetune", "both")
"""Where stage B may start (:attr:`StageSettings.start`)."""

SIM_COLLISION = 1e6
"""The simulator's contact stiffness (:class:`sim.Simulator`) [J/m^3], which both stages use."""

SETTLE_FRAMES = 250
"""Most frames settling simulates (:func:`warpgarment.fit.settle.settle`)."""
SETTLE_DAMPING = 10.0
"""Velocity damping [1/s] while settling (the simulator's default is 0.5): near critical for a
loose panel's swing. Damping changes the path, not the equilibrium."""
STRAIN_CORRECTIONS = 2
"""Most strain corrections :func:`warpgarment.fit.settle.settle_fitted` tries after settling on a
re-flattened pattern."""


@dataclass(frozen=True)
class StageSettings:
    """One fitting stage: how long, how fast, which loss."""

    iterations: int
    lr: float
    """Adam's learning rate."""
    weights: dict
    """Loss term (:data:`WEIGHT_TERMS`) -> weight; a term not named is off."""
    patience: int = 60
    """Stop when the best loss has not improved by ``tol`` (relative) for this many iterations."""
    tol: float = 1e-3
    collision_stiffness: float = 2500.0
    """kappa of the collision term kappa * relu(eps - d)^3 [J/m^3]: the published 2,500, or the
    simulator's (:data:`SIM_COLLISION`), under which a fitted garment starts as the simulator
    will hold it."""
    margin: float = 2e-3
    """eps of the collision term [m]."""
    visibility: str = "two_layers"
    """Which faces the image terms see (:data:`VISIBILITY`): ``two_layers`` (the published
    test: the front two surfaces of garment and body together) or ``front`` (the garment's front
    surface, in front of the body unless the body is more than ``visibility_tolerance``
    nearer)."""
    visibility_tolerance: float = 0.01
    """With ``front``: how far [m] inside the body a garment surface may lie and still be seen
    (D's prediction starts partly inside it)."""
    start: str = "finetune"
    """Stage B only: where it starts (:data:`STAGE_B_STARTS`). ``finetune``: stage A's result
    (the published schedule); ``both``: stage B from stage A's result and from D's raw
    prediction, keeping the run that ends at the lower loss (twice stage B's time)."""


@dataclass(frozen=True)
class SettleSettings:
    """Settling the fitted garment to rest on the still body."""

    frames: int = SETTLE_FRAMES
    """Most frames simulated (0: no settling)."""
    damping: float = SETTLE_DAMPING
    corrections: int = STRAIN_CORRECTIONS


STAGE_A = StageSettings(300, 1e-4, {"cd": 1.0, "normal": 1.0, "occupancy": 1.0, "strain": 0.1,
                                    "bend": 1.0, "gravity": 1.0, "collision": 1.0,
                                    "anchor": 1.0}, collision_stiffness=SIM_COLLISION)
"""Stage A, fine-tuning D's point MLP: the published weights with strain at 1/10, the
simulator's contact stiffness and the anchor (docs/FIT.md)."""
STAGE_B = StageSettings(400, 1e-4, {"cd": 1.0, "normal": 2.0, "strain": 0.2, "bend": 5.0,
                                    "gravity": 1.0, "collision": 1.0, "anchor": 1.0},
                        collision_stiffness=SIM_COLLISION)
"""Stage B, refining the vertices: the published weights, the simulator's contact stiffness and
the anchor."""


@dataclass(frozen=True)
class FitSettings:
    """Everything :func:`warpgarment.fit.fit` runs by, for one category."""

    stage_a: StageSettings = STAGE_A
    stage_b: StageSettings = STAGE_B
    settle: SettleSettings = field(default_factory=SettleSettings)
    clearance: float | None = CLEARANCE
    """How far [m] D's prediction is moved out of the body before fitting (None or 0: as D puts
    it)."""

    @classmethod
    def for_category(cls, category: str, overrides: dict | None = None) -> FitSettings:
        """The defaults with ``category``'s :data:`CATEGORY_OVERRIDES`, then ``overrides``
        (dotted path -> value) over them."""
        return cls().updated(CATEGORY_OVERRIDES.get(category, {})).updated(overrides or {})

    def updated(self, overrides: dict) -> FitSettings:
        """These settings with ``overrides`` (dotted path -> value, :func:`parse_overrides`)
        set, checked (:meth:`check`)."""
        out = self
        for path, value in overrides.items():
            out = _set(out, path.split("."), value, path)
        return out.check()

    def check(self) -> FitSettings:
        """Raise a ValueError naming the setting if one is out of its range; else ``self``."""
        for name in ("stage_a", "stage_b"):
            s = getattr(self, name)
            if int(s.iterations) != s.iterations or s.iterations < 0:
                raise ValueError(f"{name}.iterations {s.iterations!r}: expected 0 or more")
            if not (math.isfinite(s.lr) and s.lr > 0):
                raise ValueError(f"{name}.lr {s.lr!r}: expected a learning rate > 0")
            if s.visibility not in VISIBILITY:
                raise ValueError(f"{name}.visibility {s.visibility!r}: expected one of "
                                 f"{', '.join(VISIBILITY)}")
            for term, w in s.weights.items():
                if term not in WEIGHT_TERMS or not (math.isfinite(w) and w >= 0):
                    raise ValueError(f"{name}.weights.{term} {w!r}: expected a term of "
                                     f"{', '.join(WEIGHT_TERMS)} and a weight >= 0")
        if self.stage_b.start not in STAGE_B_STARTS:
            raise ValueError(f"stage_b.start {self.stage_b.start!r}: expected one of "
                             f"{', '.join(STAGE_B_STARTS)}")
        st = self.settle
        if int(st.frames) != st.frames or st.frames < 0:
            raise ValueError(f"settle.frames {st.frames!r}: expected 0 (no settling) or more")
        if int(st.corrections) != st.corrections or st.corrections < 0:
            raise ValueError(f"settle.corrections {st.corrections!r}: expected 0 or more")
        if self.clearance is not None and not (math.isfinite(self.clearance)
                                               and 0 <= self.clearance <= 0.05):
            raise ValueError(f"clearance {self.clearance!r}: expected 0 to 0.05 m")
        return self

    def summary(self) -> dict:
        """What a report records of them: the stages' visibility (stage A's), learning rates,
        stage B's start and weights, and the clearance."""
        return {"visibility": self.stage_a.visibility, "stage_a_lr": self.stage_a.lr,
                "stage_b_lr": self.stage_b.lr, "stage_b_start": self.stage_b.start,
                "stage_b_weights": dict(self.stage_b.weights), "clearance": self.clearance}


CATEGORY_OVERRIDES = {
    "jacket": {"stage_a.visibility": "front", "stage_b.visibility": "front",
               "stage_b.lr": 2e-4, "stage_b.start": "both", "stage_b.weights.contact": 0.1},
    "skirt": {"stage_b.weights.crush": 10.0},
}
"""Per category, what its fits set over the defaults (each measured on unseen and validation
images, docs/FIT.md): on jackets the image terms see the garment's front surface ("What the
image terms see"), stage B runs at twice the rate ("Stage B on jackets") from both starts
("Where stage B starts") and draws the cloth near the body onto it ("Cloth drawn onto the
body"); on skirts stage B adds the barrier against crushed triangles ("A barrier against crushed
triangles")."""


def _set(obj, keys: list, value, path: str):
    """``obj`` (a settings dataclass or a weights dict) with ``keys`` set to ``value``."""
    key, rest = keys[0], keys[1:]
    if isinstance(obj, dict):  # a stage's weights
        if rest or key not in WEIGHT_TERMS:
            raise ValueError(f"setting {path!r}: the weights' terms are "
                             f"{', '.join(WEIGHT_TERMS)}")
        return {**obj, key: _number(value, float, path)}
    names = {f.name: f for f in fields(obj)}
    if key not in names:
        raise ValueError(f"setting {path!r}: {key!r} is not one of {', '.join(names)}")
    current = getattr(obj, key)
    if rest:
        if not (isinstance(current, dict) or hasattr(current, "__dataclass_fields__")):
            raise ValueError(f"setting {path!r}: {key!r} has no fields")
        return replace(obj, **{key: _set(current, rest, value, path)})
    if isinstance(current, dict) or hasattr(current, "__dataclass_fields__"):
        raise ValueError(f"setting {path!r}: name one of its fields ({path}.NAME=VALUE)")
    if isinstance(current, bool) or current is None or isinstance(current, float):
        kind = float
    else:
        kind = type(current)
    if key == "clearance" and (value is None or str(value).lower() == "none"):
        return replace(obj, clearance=None)
    return replace(obj, **{key: _number(value, kind, path) if kind in (int, float)
                           else str(value)})


def _number(value, kind, path: str):
    """``value`` (a number, or its text) as ``kind`` (int or float)."""
    try:
        v = kind(value.strip() if isinstance(value, str) else value)
        if kind is int and not isinstance(value, str) and v != value:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"setting {path}={value!r}: expected "
                         f"{'an integer' if kind is int else 'a number'}") from None
    return v


def parse_overrides(items, option: str = "--set") -> dict:
    """``["stage_b.lr=2e-4", ...]`` -> {dotted path: value text}; the paths are checked against
    :class:`FitSettings`' fields, and the values against their types and ranges, with an error
    naming ``option`` and the item."""
    out = {}
    for item in items or ():
        path, eq, value = str(item).partition("=")
        if not eq or not path:
            raise ValueError(f"{option} {item!r}: expected NAME=VALUE, e.g. stage_b.lr=2e-4")
        out[path.strip()] = value.strip()
    try:
        FitSettings().updated(out)
    except ValueError as exc:
        raise ValueError(f"{option}: {exc}") from None
    return out
