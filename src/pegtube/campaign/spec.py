"""Campaign specification (TOML or flags) and the deterministic list of trials it stands for."""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from pegtube.control.config import GAUSSIAN_99_RADIUS, InsertionConfig
from pegtube.control.strategies import STRATEGIES, make_strategy
from pegtube.errors import PegtubeError, check_bool, check_choice, check_number
from pegtube.geometry.parts import MAX_PEG_CHAMFER_DEG
from pegtube.sim.faults import FAULT_CLASSES

#: InsertionConfig fields a campaign sets from its own keys (not allowed in ``search``)
_SET_BY_CAMPAIGN = ("method", "max_search_time_s", "start_uncertainty_mm", "start_sigma_mm")
_RANGES = ("peg_radius_mm", "clearance_mm", "tilt_deg", "offset_frac", "force_noise_n",
           "repeatability_mm")
# what the simulated cell can hold (its table is 400 mm square) and what is still a peg in a tube
_BOUNDS: dict[str, tuple[float, float]] = {
    "peg_radius_mm": (0.0, 60.0), "clearance_mm": (0.0, 5.0), "tilt_deg": (0.0, 30.0),
    "offset_frac": (0.0, 3.0), "force_noise_n": (0.0, 5.0), "repeatability_mm": (0.0, 2.0),
    "wall_mm": (0.0, 30.0), "tube_height_mm": (5.0, 200.0)}
_POSITIVE = ("peg_radius_mm", "clearance_mm")
_MAX_START_MM = 150.0
#: the most episodes one campaign may hold (strategies x fault classes x trials)
MAX_TRIALS = 1_000_000
#: a campaign's default search budget [s of robot time]: a blind spiral far from the hole searches
#: for many minutes (one trial once took 803 s), so an unbudgeted campaign of 4 trials took 9 min
DEFAULT_SEARCH_BUDGET_S = 120.0
#: what a stored spec that lacks a key meant when it was written (before the key had this default)
STORED_DEFAULTS: dict[str, Any] = {"max_search_time_s": 0.0}


@dataclass(frozen=True)
class CampaignSpec:
    """N seeded trials per strategy and fault class, the same trials for every one of them.

    Lengths in [mm], angles in [deg]. Ranges are ``[low, high]`` pairs drawn uniformly per trial;
    a single value fixes the parameter.

    Attributes:
        trials: trials per strategy.
        seed: campaign seed; trial i draws from ``default_rng([seed, i])``.
        strategies: names from ``pegtube.control.STRATEGIES``.
        faults: fault classes from ``pegtube.sim.FAULT_CLASSES`` ("none": no fault); every trial
            runs once per strategy and fault class.
        peg_radius_mm: peg radius r (range allowed).
        clearance_mm: radial clearance R1 - r (range allowed).
        wall_mm: tube wall R2 - R1 (not used with ``plate``).
        plate: holes in a plate (no outer rim) instead of tubes; ``outer_radius_mm`` of the
            trials is ``inf``.
        tube_height_mm: tube height H.
        chamfer_mm, chamfer_angle_deg: a chamfer on the inner edge (radial width, angle from
            the face); 0: a sharp edge.
        peg_chamfer_mm, peg_chamfer_angle_deg: a chamfer on the peg's bottom edge (radial width,
            angle from the cap face); 0: a sharp edge.
        tilt_deg: search tilt (range allowed).
        offset_frac: start offset distance as a fraction of r, drawn in this range (random
            direction).
        offset_sigma_mm: if > 0, the start offsets are Gaussian instead: x and y drawn
            independently with this standard deviation [mm] (a vision system's error);
            ``offset_frac`` is then not used.
        offset_uniform_mm: if > 0, the start offsets are x and y drawn independently and uniformly
            in [-this, this] [mm] (IndustReal's observation noise); ``offset_frac`` is then not
            used. Not with ``offset_sigma_mm``.
        ideal: switch off the imperfections (friction stays).
        force_noise_n: F/T noise, 1 sigma (range allowed; the paper's +-0.15 N is 0.05).
        repeatability_mm: robot repeatability (range allowed; the paper's 0.1).
        friction: peg-tube friction coefficient.
        grasp_tilt_deg, grasp_offset_mm: a crooked grasp, unknown to the controller: each trial's
            peg axis is tilted from the tool axis by an angle drawn uniformly up to
            ``grasp_tilt_deg`` toward a random azimuth, and its bottom-cap centre is off the tool
            point by a distance drawn uniformly up to ``grasp_offset_mm`` in a random direction
            (:class:`pegtube.sim.Grasp`); 0: a perfect grasp.
        calibrate_grasp: measure each trial's grasp on the plate's face beside the hole first
            (``pegtube.sim.run_episode(calibrate_grasp=True)``); plates only.
        method: localization method of the depth strategy.
        max_search_time_s: a search budget per episode (robot time before the insertion;
            ``InsertionConfig.max_search_time_s``), :data:`DEFAULT_SEARCH_BUDGET_S` by default; 0:
            none. An episode over it gives up, retracts and counts as a timeout.
        prior_from_offsets: tell every strategy the prior: the start lies within the largest
            drawn offset (+ 0.5 mm for the robot's own error) of the axis
            (``InsertionConfig.start_uncertainty_mm``); with Gaussian offsets, within the radius
            that holds 99 % of them, sqrt(2 ln 100) sigma = 3.03 sigma (+ 0.5 mm). Off: the
            controller's default, 1.5 r.
        search: settings of the procedure (``InsertionConfig``, its ``safety`` as a sub-table)
            for every trial, e.g. the cycle-time levers of docs/cycle_time.md: a
            ``[campaign.search]`` table. Not the keys the campaign sets itself (``method``,
            ``max_search_time_s``, ``start_uncertainty_mm``, ``start_sigma_mm``).
        strategy_options: options of a strategy by its name, for every trial, e.g. the spiral's
            pitch: ``[campaign.strategy_options.spiral]`` ``pitch_factor = 2.0``
            (``pegtube.control.make_strategy``'s keywords; the depth strategy's ``method`` and
            the particle filter's ``seed`` are set by the campaign).
    """

    trials: int = 50
    seed: int = 0
    strategies: tuple[str, ...] = ("depth", "spiral", "force", "particle")
    faults: tuple[str, ...] = ("none",)
    peg_radius_mm: float | tuple[float, float] = (9.0, 9.0)
    clearance_mm: float | tuple[float, float] = (0.10, 0.10)
    wall_mm: float = 3.0
    plate: bool = False
    tube_height_mm: float = 40.0
    chamfer_mm: float = 0.0
    chamfer_angle_deg: float = 45.0
    peg_chamfer_mm: float = 0.0
    peg_chamfer_angle_deg: float = 45.0
    tilt_deg: float | tuple[float, float] = (7.5, 7.5)
    offset_frac: float | tuple[float, float] = (0.0, 1.2)
    offset_sigma_mm: float = 0.0
    offset_uniform_mm: float = 0.0
    ideal: bool = False
    force_noise_n: float | tuple[float, float] = (0.05, 0.05)
    repeatability_mm: float | tuple[float, float] = (0.1, 0.1)
    friction: float = 0.3
    grasp_tilt_deg: float = 0.0
    grasp_offset_mm: float = 0.0
    calibrate_grasp: bool = False
    method: str = "auto"
    prior_from_offsets: bool = False
    max_search_time_s: float = DEFAULT_SEARCH_BUDGET_S
    search: dict[str, Any] = field(default_factory=dict)
    strategy_options: dict[str, dict[str, Any]] = field(default_factory=dict)

    def prior_radius_mm(self, peg_radius_mm: float) -> float:
        """The prior radius handed to the strategies with ``prior_from_offsets`` [mm]."""
        if self.offset_sigma_mm > 0:
            return GAUSSIAN_99_RADIUS * self.offset_sigma_mm + 0.5
        if self.offset_uniform_mm > 0:  # the square's corner
            return math.sqrt(2.0) * self.offset_uniform_mm + 0.5
        return self.range_of("offset_frac")[1] * peg_radius_mm + 0.5

    def range_of(self, name: str) -> tuple[float, float]:
        """A range field as (low, high) (construction widened single values)."""
        v = getattr(self, name)
        return (float(v[0]), float(v[1]))

    def __post_init__(self) -> None:
        check_number("trials", self.trials, lo=1, hi=MAX_TRIALS, integer=True)
        check_number("seed", self.seed, lo=0, hi=2**63 - 1, integer=True)
        for name in ("strategies", "faults"):
            v = getattr(self, name)
            if not (isinstance(v, list | tuple) and v and all(isinstance(x, str) for x in v)):
                raise PegtubeError(f"{name}={v!r}: a list of names is required")
        bad = [s for s in self.strategies if s not in STRATEGIES]
        if bad:
            raise PegtubeError(f"strategies={list(self.strategies)!r}: unknown {bad}; allowed: "
                               f"{', '.join(STRATEGIES)}")
        bad = [f for f in self.faults if f not in FAULT_CLASSES]
        if bad:
            raise PegtubeError(f"faults={list(self.faults)!r}: unknown {bad}; allowed: "
                               f"{', '.join(FAULT_CLASSES)}")
        total = self.trials * len(self.strategies) * len(self.faults)
        if total > MAX_TRIALS:
            raise PegtubeError(f"trials={self.trials} x {len(self.strategies)} strategies x "
                               f"{len(self.faults)} fault classes = {total} episodes; allowed: at most "
                               f"{MAX_TRIALS}")
        for name in _RANGES:
            v = getattr(self, name)
            pair = (v, v) if not isinstance(v, list | tuple) else tuple(v)
            if len(pair) != 2:
                raise PegtubeError(f"{name}={v!r}: a number or a [low, high] pair is required")
            lo_ok, hi_ok = _BOUNDS[name]
            lo, hi = (check_number(name, x, lo=lo_ok, hi=hi_ok, lo_open=name in _POSITIVE) for x in pair)
            if lo > hi:
                raise PegtubeError(f"{name}=[{lo:g}, {hi:g}]: low > high; allowed: low <= high")
            object.__setattr__(self, name, (lo, hi))
        tilt = self.range_of("tilt_deg")
        if tilt[0] <= 0:
            raise PegtubeError(f"tilt_deg={list(tilt)}: allowed 0 < tilt <= 30 (the method needs a tilt)")
        check_number("wall_mm", self.wall_mm, lo=0.0, lo_open=True, hi=_BOUNDS["wall_mm"][1])
        check_number("tube_height_mm", self.tube_height_mm, lo=5.0, hi=_BOUNDS["tube_height_mm"][1])
        check_number("chamfer_mm", self.chamfer_mm, lo=0.0, hi=5.0 if self.plate else self.wall_mm,
                     hi_open=not self.plate)
        check_number("chamfer_angle_deg", self.chamfer_angle_deg, lo=0.0, lo_open=True, hi=45.0)
        check_number("peg_chamfer_mm", self.peg_chamfer_mm, lo=0.0,
                     hi=0.5 * self.range_of("peg_radius_mm")[0])
        check_number("peg_chamfer_angle_deg", self.peg_chamfer_angle_deg, lo=0.0, lo_open=True,
                     hi=MAX_PEG_CHAMFER_DEG)
        check_number("friction", self.friction, lo=0.0, hi=2.0)
        check_number("grasp_tilt_deg", self.grasp_tilt_deg, lo=0.0, hi=5.0)
        check_number("grasp_offset_mm", self.grasp_offset_mm, lo=0.0, hi=2.0)
        check_number("max_search_time_s", self.max_search_time_s, lo=0.0, hi=3600.0)
        check_number("offset_sigma_mm", self.offset_sigma_mm, lo=0.0, hi=_MAX_START_MM / 5)
        check_number("offset_uniform_mm", self.offset_uniform_mm, lo=0.0, hi=_MAX_START_MM / 2)
        if self.offset_uniform_mm > 0 and self.offset_sigma_mm > 0:
            raise PegtubeError("offset_uniform_mm and offset_sigma_mm: give one start error, not both")
        check_bool("ideal", self.ideal)
        check_bool("plate", self.plate)
        check_bool("prior_from_offsets", self.prior_from_offsets)
        check_bool("calibrate_grasp", self.calibrate_grasp)
        if self.calibrate_grasp and not self.plate:
            raise PegtubeError("calibrate_grasp = true needs plate = true: the grasp is measured on a "
                               "flat face beside the hole, which a tube's wall is too narrow for")
        check_choice("method", self.method, ("auto", "argmin", "cusp", "fit", "particle"))
        if not isinstance(self.search, dict):
            raise PegtubeError(f"search={self.search!r}: a table of InsertionConfig settings is required")
        own = sorted(set(self.search) & set(_SET_BY_CAMPAIGN))
        if own:
            raise PegtubeError(f"search: {own} are set by the campaign's own keys (method, "
                               "max_search_time_s, prior_from_offsets with offset_sigma_mm): set by the "
                               "campaign itself; allowed: any other InsertionConfig field")
        InsertionConfig.from_mapping(self.search, "search")  # one-line errors now, not in a worker
        self._check_strategy_options()
        reach = self.range_of("offset_frac")[1] * self.range_of("peg_radius_mm")[1]
        if reach > _MAX_START_MM:
            raise PegtubeError(f"offset_frac x peg_radius_mm reaches {reach:g} mm; the simulated cell allows "
                               f"start offsets up to {_MAX_START_MM:g} mm")

    def _check_strategy_options(self) -> None:
        opts = self.strategy_options
        if not (isinstance(opts, dict) and all(isinstance(v, dict) for v in opts.values())):
            raise PegtubeError(f"strategy_options={opts!r}: a table of tables is required, "
                               "e.g. [campaign.strategy_options.spiral] pitch_factor = 2.0")
        for name, kw in opts.items():
            if name not in self.strategies:
                raise PegtubeError(f"strategy_options.{name}: {name!r} is not one of this campaign's "
                                   f"strategies; allowed: {', '.join(self.strategies)}")
            own = sorted(set(kw) & {"method", "seed"})
            if own:
                raise PegtubeError(f"strategy_options.{name}: {own} are set by the campaign itself "
                                   "(method, and the particle filter's seed from the trial)")
            try:
                make_strategy(name, **kw)
            except TypeError as exc:
                raise PegtubeError(f"strategy_options.{name}: {exc}; allowed: the keywords of "
                                   f"{STRATEGIES[name].__name__}") from None

    @classmethod
    def from_mapping(cls, data: dict[str, Any]) -> CampaignSpec:
        """Build from a dict (a TOML table or JSON); scalars for ranges are widened to [x, x]."""
        if not isinstance(data, dict):
            raise PegtubeError(f"a campaign spec is a table of keys, not {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise PegtubeError(f"unknown campaign keys {sorted(unknown)}; allowed: {sorted(known)}")
        kw: dict[str, Any] = {}
        for k, v in data.items():
            if k in _RANGES and isinstance(v, list | tuple) and len(v) == 1:
                v = v[0]
            elif k in ("strategies", "faults"):
                v = tuple(v) if isinstance(v, list | tuple) else (v,)
            kw[k] = v
        return cls(**kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> CampaignSpec:
        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise PegtubeError(f"cannot read {path}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise PegtubeError(f"{path}: not valid TOML ({exc})") from None
        try:
            return cls.from_mapping(data.get("campaign", data))
        except PegtubeError as exc:
            raise PegtubeError(f"{path}: {exc}") from None

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


@dataclass(frozen=True)
class TrialSpec:
    """One trial: everything needed to replay it alone."""

    trial: int
    strategy: str
    seed: int
    peg_radius_mm: float
    inner_radius_mm: float
    outer_radius_mm: float  # inf: a hole in a plate
    tube_height_mm: float
    tilt_deg: float
    offset_x_mm: float
    offset_y_mm: float
    ideal: bool
    friction: float
    method: str = "auto"
    force_noise_n: float = 0.05
    repeatability_mm: float = 0.1
    fault: str = "none"
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[int, str, str]:
        return (self.trial, self.strategy, self.fault)

    @property
    def offset_mm(self) -> float:
        return math.hypot(self.offset_x_mm, self.offset_y_mm)


def make_trials(spec: CampaignSpec) -> list[TrialSpec]:
    """The campaign's trials, trial-major: trial i has the same draws for every strategy and fault."""
    out: list[TrialSpec] = []
    for i in range(spec.trials):
        rng = np.random.default_rng([spec.seed, i])
        r = float(rng.uniform(*spec.range_of("peg_radius_mm")))
        c = float(rng.uniform(*spec.range_of("clearance_mm")))
        tilt = float(rng.uniform(*spec.range_of("tilt_deg")))
        d = float(rng.uniform(*spec.range_of("offset_frac"))) * r
        ph = float(rng.uniform(0.0, 2 * math.pi))
        seed = int(rng.integers(0, 2**31 - 1))
        noise = float(rng.uniform(*spec.range_of("force_noise_n")))
        repeat = float(rng.uniform(*spec.range_of("repeatability_mm")))
        if spec.offset_sigma_mm > 0:  # drawn last: every other draw of the trial stays the same
            ex, ey = (float(v) for v in rng.normal(0.0, spec.offset_sigma_mm, 2))
            d, ph = math.hypot(ex, ey), math.atan2(ey, ex)
        elif spec.offset_uniform_mm > 0:
            ex, ey = (float(v) for v in rng.uniform(-spec.offset_uniform_mm, spec.offset_uniform_mm, 2))
            d, ph = math.hypot(ex, ey), math.atan2(ey, ex)
        grasp = _grasp(spec, i)
        for f in spec.faults:
            for s in spec.strategies:
                outer = math.inf if spec.plate else r + c + spec.wall_mm
                extra: dict[str, Any] = ({"start_uncertainty_mm": spec.prior_radius_mm(r)}
                                         if spec.prior_from_offsets else {})
                if spec.max_search_time_s > 0:
                    extra["max_search_time_s"] = spec.max_search_time_s
                if spec.prior_from_offsets and spec.offset_sigma_mm > 0:
                    extra["start_sigma_mm"] = spec.offset_sigma_mm
                if spec.chamfer_mm > 0:
                    extra.update(chamfer_mm=spec.chamfer_mm, chamfer_angle_deg=spec.chamfer_angle_deg)
                if spec.peg_chamfer_mm > 0:
                    extra.update(peg_chamfer_mm=spec.peg_chamfer_mm,
                                 peg_chamfer_angle_deg=spec.peg_chamfer_angle_deg)
                if spec.search:
                    extra["search"] = dict(spec.search)
                if s in spec.strategy_options:
                    extra["strategy_options"] = dict(spec.strategy_options[s])
                if grasp:
                    extra["grasp"] = dict(grasp)
                if spec.calibrate_grasp:
                    extra["calibrate_grasp"] = True
                out.append(TrialSpec(i, s, seed, r, r + c, outer, spec.tube_height_mm,
                                     tilt, d * math.cos(ph), d * math.sin(ph), spec.ideal, spec.friction,
                                     spec.method, noise, repeat, f, extra))
    return out


def _grasp(spec: CampaignSpec, i: int) -> dict[str, Any]:
    """Trial ``i``'s crooked grasp (``pegtube.sim.Grasp``'s fields), or {} for a perfect one; from
    a stream of its own, so that every other draw of the trial is the one without it."""
    if spec.grasp_tilt_deg == 0 and spec.grasp_offset_mm == 0:
        return {}
    rng = np.random.default_rng([spec.seed, i, 1])
    tilt = float(rng.uniform(0.0, spec.grasp_tilt_deg))
    azimuth = float(rng.uniform(0.0, 360.0))
    d = float(rng.uniform(0.0, spec.grasp_offset_mm))
    ph = float(rng.uniform(0.0, 2 * math.pi))
    return {"tilt_deg": tilt, "tilt_azimuth_deg": azimuth, "offset_mm": [d * math.cos(ph), d * math.sin(ph)]}
