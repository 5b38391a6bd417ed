"""Planner configurations: one parser for the command line, the benchmark, batch queries and suites.

A planner configuration is a planner name and settings. Written as text (``plan --planner``,
``bench --planners``, a batch query's ``planner``)::

    apf-rrt-connect(step=0.5,C=1,K=0.3,R=0.05,attraction=sample_and_goal,goal_weight=0.5)
    rrt-connect(step=2)
    ompl-rrtconnect(range=0.6,validator=ours)

or as a table (a suite's ``[planner]``: ``name = "apf-rrt-connect"``, ``step = 0.2`` ...).

Settings (:data:`SETTINGS`), the one canonical key set:

=================  =====================================  ==========================================
key                planners                               meaning
=================  =====================================  ==========================================
``step``           apf-rrt-connect, rrt-connect           step of EXTEND/CONNECT, space units (rad)
``C``, ``K``       apf-rrt-connect                        attraction and repulsion gains (``K`` >= 0)
``R``              apf-rrt-connect                        radius of influence of the repulsion (m)
``attraction``     apf-rrt-connect                        an :class:`~manip_planner.planners.Attraction`
``goal_weight``    apf-rrt-connect                        goal attraction weight (``sample_and_goal``)
``postprocess``    apf-rrt-connect, rrt-connect           ``true``: shortening + smoothing (default)
``loop``           apf-rrt-connect, rrt-connect           ``auto`` (default), ``python`` or ``compiled``
                                                          (:class:`~manip_planner.planners.RRTConnect`)
``range``          OMPL and RoboPlan variants             OMPL RRTConnect's range / RoboPlan RRT's
                                                          ``max_connection_distance``, space units
``validator``      OMPL variants                          ``ompl`` (its own) or ``ours``
``padding``        OMPL and RoboPlan variants             the benchmark plans and checks the run at this
                                                          padding (m) instead of the robot's (0 allowed)
=================  =====================================  ==========================================

Old spelling: ``step_size`` is read as ``step`` (suite files written before the keys were unified
use it). Unknown planners and settings raise :class:`~manip_planner.errors.UnknownNameError`
listing the valid ones; malformed values raise :class:`~manip_planner.errors.InvalidParameterError`.
Nothing is built while parsing; :meth:`PlannerSpec.build` builds our planner objects.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from manip_planner.bench.ompl_adapter import VARIANTS as OMPL_VARIANTS
from manip_planner.bench.roboplan_adapter import VARIANTS as ROBOPLAN_VARIANTS
from manip_planner.errors import InvalidParameterError, UnknownNameError, check_positive
from manip_planner.planners.arm_loop import LOOP_KINDS

#: Our planners (run through :func:`manip_planner.solve`).
OURS = ("apf-rrt-connect", "rrt-connect")
#: Every planner name.
PLANNERS = OURS + OMPL_VARIANTS + ROBOPLAN_VARIANTS
#: Settings each planner accepts, with their type.
SETTINGS: dict[str, dict[str, type]] = {
    "apf-rrt-connect": {"step": float, "C": float, "K": float, "R": float, "attraction": str, "goal_weight": float,
                        "postprocess": bool, "loop": str},
    "rrt-connect": {"step": float, "postprocess": bool, "loop": str},
    **{v: {"range": float, "validator": str, "padding": float} for v in OMPL_VARIANTS},
    **{v: {"range": float, "padding": float} for v in ROBOPLAN_VARIANTS},
}
#: Largest ``padding`` setting, m (the checker's own limit).
MAX_PADDING_M = 0.2
#: Old spellings of setting keys, and their canonical key.
OLD_SPELLINGS = {"step_size": "step"}
#: Settings that may be zero.
ZERO_ALLOWED = ("K", "goal_weight", "padding")
#: Largest value of each numeric setting (the smallest is > 0, or >= 0 for :data:`ZERO_ALLOWED`), and the
#: smallest step: a step is a joint-space distance (rad), and beyond about pi every step crosses the whole space;
#: below 1e-3 rad the trees grow by too little to finish. Suites check the same ranges.
SETTING_BOUNDS: dict[str, tuple[float, float]] = {
    "step": (1e-3, 3.2), "range": (1e-3, 3.2), "goal_weight": (0.0, 1e3), "C": (0.0, 1e6), "K": (0.0, 1e6),
    "R": (0.0, 1e6), "padding": (0.0, MAX_PADDING_M),
}
#: Values of an OMPL variant's ``validator``: OMPL's own discrete motion validator, or our planners'
#: motion-validator object (the same instance, wrapped as an ``ompl.base.MotionValidator``).
OMPL_VALIDATORS = ("ompl", "ours")


def _attraction_modes() -> list[str]:
    from manip_planner.planners import Attraction

    return [a.value for a in Attraction]


def _text(value: object) -> str:
    return ("true" if value else "false") if isinstance(value, bool) else str(value)


@dataclass(frozen=True)
class PlannerSpec:
    """One checked planner configuration: a planner name (one of :data:`PLANNERS`) and its settings.

    ``label`` is what records and reports call it: the name alone, or ``name(key=value,...)`` when
    settings are given (it parses back to the same spec).
    """

    kind: str
    settings: tuple[tuple[str, object], ...] = ()
    label: str = ""

    def __post_init__(self) -> None:
        if not self.label:
            text = self.kind
            if self.settings:
                text += "(" + ",".join(f"{k}={_text(v)}" for k, v in self.settings) + ")"
            object.__setattr__(self, "label", text)

    @classmethod
    def from_settings(cls, kind: str, settings: Mapping[str, object] | None = None) -> PlannerSpec:
        """A checked spec from a name and a mapping of settings (text or typed values).

        Raises:
            UnknownNameError: an unknown planner, setting or value name (the valid ones listed).
            InvalidParameterError: a value of the wrong type or out of range.
        """
        if kind not in PLANNERS:
            raise UnknownNameError("planner", kind, PLANNERS)
        valid = SETTINGS[kind]
        checked: list[tuple[str, object]] = []
        for raw_key, value in (settings or {}).items():
            key = OLD_SPELLINGS.get(raw_key, raw_key)
            if key not in valid:
                raise UnknownNameError(f"{kind} setting", raw_key, valid)
            if key in dict(checked):
                raise InvalidParameterError(f"planner {kind}: {key} is given twice")
            checked.append((key, _check_value(kind, key, valid[key], value)))
        return cls(kind, tuple(checked))

    @property
    def is_ompl(self) -> bool:
        return self.kind in OMPL_VARIANTS

    @property
    def is_roboplan(self) -> bool:
        return self.kind in ROBOPLAN_VARIANTS

    @property
    def is_reference(self) -> bool:
        """A reference planner (OMPL or RoboPlan), run by the benchmark's adapters, not one of ours."""
        return self.is_ompl or self.is_roboplan

    def get(self, key: str, default: object = None) -> object:
        return dict(self.settings).get(key, default)

    def number(self, key: str) -> float | None:
        """A numeric setting (checked by :meth:`from_settings`) as a float; ``None`` when it is not set."""
        value = self.get(key)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidParameterError(f"planner {self.label}: {key} must be a number, got {value!r}")
        return float(value)

    @property
    def postprocess(self) -> bool:
        """Whether our planner's path is shortened and smoothed (OMPL variants say it by their name)."""
        return bool(self.get("postprocess", True))

    def build(self, space=None, apf=None):
        """Our planner object (an :class:`~manip_planner.planners.RRTConnect`) named by ``label``.

        Args:
            space: the planning space; its APF gains fill those the spec leaves out.
            apf: APF gains to use instead of the space's (a benchmark problem may prescribe them).

        Raises:
            InvalidParameterError: an OMPL or RoboPlan variant (run by the benchmark's adapters), or
                some but not all of ``C``, ``K``, ``R`` given with neither ``space`` nor ``apf``.
        """
        from manip_planner.planners import APFSteering, Attraction, RRTConnect, StraightSteering
        from manip_planner.spaces.base import APFParams

        if self.is_reference:
            raise InvalidParameterError(
                f"{self.kind} is {'an OMPL' if self.is_ompl else 'a RoboPlan'} planner (a reference of the benchmark,"
                f" run by its adapter); only {', '.join(OURS)} build a planner object"
            )
        step = self.number("step")
        if self.kind == "rrt-connect":
            return RRTConnect(StraightSteering(step), name=self.label, loop=str(self.get("loop", "auto")))
        gains = {k: v for k in ("C", "K", "R") if (v := self.number(k)) is not None}
        base = apf if apf is not None else (space.default_apf_params() if space is not None else None)
        params = None  # None: the space's gains, looked up when steering
        if base is not None:
            params = APFParams(attraction_gain=gains.get("C", base.attraction_gain),
                               repulsion_gain=gains.get("K", base.repulsion_gain),
                               influence_radius=gains.get("R", base.influence_radius))
        elif len(gains) == 3:
            params = APFParams(attraction_gain=gains["C"], repulsion_gain=gains["K"], influence_radius=gains["R"])
        elif gains:
            raise InvalidParameterError(f"planner {self.label}: the gains it does not set are the space's; "
                                        "build it with the planning space")
        goal_weight = self.number("goal_weight")
        attraction = Attraction(self.get("attraction", Attraction.SAMPLE.value))
        steering = APFSteering(step_size=step, params=params, attraction=attraction)
        if goal_weight is not None:
            steering = dataclasses.replace(steering, goal_weight=goal_weight)
        return RRTConnect(steering, name=self.label, loop=str(self.get("loop", "auto")))

    def pipeline(self):
        """The post-processing passes of our planner: the default pipeline, or none (``postprocess=false``)."""
        from manip_planner.postprocess import Pipeline

        return Pipeline() if self.postprocess else Pipeline(passes=())


def _check_value(kind: str, key: str, kind_of: type, value: object) -> object:
    if kind_of is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise InvalidParameterError(f"planner {kind}: {key} must be true or false, got {value!r}")
    if kind_of is float:
        if isinstance(value, bool):
            raise InvalidParameterError(f"planner {kind}: {key} must be a number, got {value!r}")
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise InvalidParameterError(f"planner {kind}: {key} must be a number, got {value!r}") from None
        number = check_positive(f"planner {kind}: {key}", number, allow_zero=key in ZERO_ALLOWED)
        low, high = SETTING_BOUNDS.get(key, (0.0, math.inf))
        if not low <= number <= high:
            raise InvalidParameterError(f"planner {kind}: {key} must be in [{low:g}, {high:g}], got {value!r}")
        return number
    value = str(getattr(value, "value", value))  # an Attraction member reads as its value
    what, valid = {"validator": ("OMPL motion validator", list(OMPL_VALIDATORS)),
                   "loop": ("planner loop", list(LOOP_KINDS))}.get(key, ("attraction mode", _attraction_modes()))
    if value not in valid:
        raise UnknownNameError(what, value, valid)
    return value


def split_top(text: str) -> list[str]:
    """Split on commas outside parentheses; blank items dropped."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts if p.strip()]


def parse_planner(text: str) -> PlannerSpec:
    """``"apf-rrt-connect(step=0.5,K=40)"`` -> its spec (one planner).

    Raises:
        UnknownNameError: an unknown planner or setting (the message lists the valid ones).
        InvalidParameterError: malformed text or a bad value.
    """
    m = re.fullmatch(r"([A-Za-z0-9_+\-]+)\s*(?:\((.*)\))?", text.strip())
    if not m:
        raise InvalidParameterError(f"malformed planner {text!r}; write name or name(key=value,...)")
    kind, args = m.group(1), m.group(2)
    if kind not in PLANNERS:
        raise UnknownNameError("planner", kind, PLANNERS)
    settings: dict[str, object] = {}
    for arg in split_top(args or ""):
        key, eq, value = arg.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not key:
            raise InvalidParameterError(f"planner {kind}: setting {arg!r} must be key=value")
        if key in settings:
            raise InvalidParameterError(f"planner {kind}: {key} is given twice")
        settings[key] = value
    return PlannerSpec.from_settings(kind, settings)


def parse_planners(text: str | Sequence[str]) -> list[PlannerSpec]:
    """``"apf-rrt-connect(step=0.5,K=40),rrt-connect"`` (or a list of such items) -> planner specs.

    Raises:
        UnknownNameError: an unknown planner or setting (the message lists the valid ones).
        InvalidParameterError: a malformed setting, a repeated planner, or none at all.
    """
    items = split_top(text) if isinstance(text, str) else [t.strip() for t in text]
    specs: list[PlannerSpec] = []
    for item in items:
        spec = parse_planner(item)
        if spec.label in {s.label for s in specs}:
            raise InvalidParameterError(f"planner {spec.label} is listed twice")
        specs.append(spec)
    if not specs:
        raise InvalidParameterError(f"no planner given; valid planners: {', '.join(PLANNERS)}")
    return specs


def parse_our_planner(text: str) -> PlannerSpec:
    """One of our planners (:data:`OURS`) from text; OMPL and RoboPlan variants are refused (they need the
    benchmark).

    Raises:
        UnknownNameError: an unknown planner or setting, or a reference planner (our planners listed).
        InvalidParameterError: malformed text or a bad value.
    """
    spec = parse_planner(text)
    if spec.is_reference:
        raise UnknownNameError("planner", spec.kind, OURS)
    return spec


__all__ = [
    "OLD_SPELLINGS",
    "OMPL_VALIDATORS",
    "OURS",
    "PLANNERS",
    "PlannerSpec",
    "SETTINGS",
    "parse_our_planner",
    "parse_planner",
    "parse_planners",
    "split_top",
]
