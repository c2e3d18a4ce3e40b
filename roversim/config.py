"""Typed scenario schema, YAML loading and command-line overrides.

A scenario is a YAML file (the shipped ones are package data, ``roversim/scenarios/``, see
:mod:`roversim.resources`); every key has a default, so an empty file is a valid scenario.
Units are in the key names (``_m``, ``_deg``, ``_s``); degrees and centimetres appear only here
and are converted to SI by the code that reads them.

Any mistake (unknown key, wrong type, value out of range, malformed YAML, missing file) raises
:class:`roversim.errors.ConfigError` naming the file, the key path, the value and what is allowed.
"""

from __future__ import annotations

import json
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from roversim import plugins, resources
from roversim.errors import ConfigError

#: the size-frequency laws a scenario may name (``terrain.site``): the presets of
#: ``roversim.terrain.sfd`` (which checks at import that it defines exactly these) and the two
#: parametric laws
SITE_NAMES: tuple[str, ...] = ("surveyor_i", "surveyor_iii", "surveyor_vi", "surveyor_vii",
                               "change3", "synthterrain_low", "viper_spec", "synthterrain_high",
                               "golombek", "power_law")

#: the soils ``slip.soil.preset`` may name (``roversim.terramechanics.soil.SOILS``, which checks
#: at import that it defines exactly these) and the drive motors ``rover.motor`` may name
#: (``roversim.terramechanics.motor.MOTORS``, the same check)
SOIL_NAMES: tuple[str, ...] = ("lunar_regolith", "lrv_design", "toyoura_sand")
MOTOR_NAMES: tuple[str, ...] = ("dc25_gear400", "dc25_gear100")

#: the built-in registration methods ``registration.method`` may name
#: (``roversim.mapping.registration.METHODS``, which checks at import that it defines exactly
#: these); any other value is a plugin (``roversim.plugins``)
REGISTRATION_METHODS: tuple[str, ...] = ("icp", "overlap_icp", "trimmed_icp", "open3d_icp", "gicp")

SHAPE_PATTERN = re.compile(r"^(prism(\d+)|cylinder|irregular)$")
SHAPES_ALLOWED = "prismN (N >= 3, e.g. prism3, prism6), cylinder, irregular"


class Strict(BaseModel):
    """Base for every section: unknown keys are errors, assignments are validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


class GroundConfig(Strict):
    """Ground surface under the rocks (see ``roversim.terrain.ground``): ``flat``, ``fbm``
    (fractal relief of ``rms_slope_deg``) or ``incline``: a uniform slope of ``incline_deg``
    rising along +x (slope and soil studies), plus fbm relief only when ``rms_slope_deg`` is
    given. ``rms_slope_deg`` null (the default) is 3 deg for fbm and no relief for an incline:
    an explicit null rather than "key present", so a dumped and reloaded scenario (a sweep's
    drive, a run's saved scenario) keeps its ground."""

    type: Literal["flat", "fbm", "incline"] = "flat"
    incline_deg: float = Field(0.0, ge=0.0, le=45.0)
    hurst: float = Field(0.7, gt=0.0, lt=1.0)
    rms_slope_deg: Optional[float] = Field(None, ge=0.0, le=30.0)
    resolution_m: float = Field(0.25, gt=0.0, le=5.0)


class CraterConfig(Strict):
    """Craters from an equilibrium size-frequency law with the Fassett-Thomson profile."""

    enabled: bool = False
    law: Literal["trask", "viper"] = "trask"
    min_diameter_m: float = Field(2.0, gt=0.0, le=1000.0)
    max_diameter_m: float = Field(20.0, gt=0.0, le=1000.0)

    @model_validator(mode="after")
    def _range(self) -> "CraterConfig":
        if self.max_diameter_m <= self.min_diameter_m:
            raise ValueError("max_diameter_m must be larger than min_diameter_m")
        return self


class TerrainConfig(Strict):
    """Rock field: size-frequency law, shapes, heights, placement."""

    site: str = "surveyor_vii"
    power_law_K_per_m2: Optional[float] = Field(None, gt=0.0)
    power_law_gamma: Optional[float] = Field(None, lt=0.0)
    golombek_k: float = Field(0.07, gt=0.0, lt=1.0)
    # the law's rock count per m^2 times this (a synthetic denser or sparser field with the same
    # size distribution: the navigation curriculum's rock-dense rungs)
    density_scale: float = Field(1.0, gt=0.0, le=20.0)
    area_m: tuple[float, float] = (100.0, 100.0)
    min_diameter_m: float = Field(0.1, gt=0.0, le=50.0)
    max_diameter_m: float = Field(2.0, gt=0.0, le=50.0)
    shapes: list[str] = Field(default_factory=lambda: ["irregular"], min_length=1)
    height_ratio_mean: float = Field(0.5, gt=0.0, le=2.0)
    height_ratio_std: float = Field(0.15, ge=0.0, le=1.0)
    height_ratio_min: float = Field(0.2, gt=0.0, le=2.0)
    height_ratio_max: float = Field(1.0, gt=0.0, le=2.0)
    burial_max_fraction: float = Field(0.5, ge=0.0, lt=1.0)
    min_spacing_m: float = Field(0.0, ge=0.0, le=10.0)
    rocks_csv: Optional[str] = None
    ground: GroundConfig = Field(default_factory=GroundConfig)
    craters: CraterConfig = Field(default_factory=CraterConfig)

    @field_validator("site")
    @classmethod
    def _site(cls, v: str) -> str:
        if v not in SITE_NAMES:
            raise ValueError(f"unknown site; allowed: {', '.join(SITE_NAMES)}")
        return v

    @field_validator("shapes")
    @classmethod
    def _shapes(cls, v: list[str]) -> list[str]:
        for s in v:
            m = SHAPE_PATTERN.match(s)
            if not m or (m.group(2) is not None and int(m.group(2)) < 3):
                raise ValueError(f"unknown shape {s!r}; allowed: {SHAPES_ALLOWED}")
        return v

    @field_validator("area_m")
    @classmethod
    def _area(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not (0.0 < v[0] <= 10000.0 and 0.0 < v[1] <= 10000.0):
            raise ValueError("both sides must be in (0, 10000] m")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "TerrainConfig":
        if self.max_diameter_m <= self.min_diameter_m:
            raise ValueError("max_diameter_m must be larger than min_diameter_m")
        if self.height_ratio_max < self.height_ratio_min:
            raise ValueError("height_ratio_max must be >= height_ratio_min")
        if self.site == "power_law" and (self.power_law_K_per_m2 is None or self.power_law_gamma is None):
            raise ValueError("site power_law needs power_law_K_per_m2 and power_law_gamma")
        return self


class WorldConfig(Strict):
    """PyBullet world: gravity body and physics time step.

    The default step is 1/120 s: at the rover's 0.1 m/s it moves 0.8 mm per step, every drive
    physics test passes unchanged against 1/240 s, and drives run about twice as fast (the
    ``realtime_factor`` benchmark, README).
    """

    gravity_body: Literal["moon", "mars", "earth"] = "moon"
    timestep_s: float = Field(1.0 / 120.0, gt=0.0, le=0.05)


class CameraConfig(Strict):
    """Mast-mounted stereo-like depth camera (``roversim.sensors``).

    Defaults follow a rover navigation-camera pair: 45 degree square field of view per camera
    (MER Navcam, Maki et al. 2003 [P]), a stereo baseline of about 20 cm and a camera bar about
    1.5 m above the ground (MER Navcam, commonly quoted [E]); the resolution is scaled down from
    the Navcam's 1024 x 1024 to 640 x 480 for speed. Disparity noise 0.2 px and a 1/16 px
    sub-pixel step are typical block-matching values [E]. The mast head (the pair's midpoint)
    is placed in the rover's base frame (x forward, z up) at ``(mast_x_m, 0, mast_height_m)``;
    the defaults are the ``camera_mount`` link of ``assets/rover/rover.urdf`` (base frame 0.4 m
    above flat ground, so the cameras stand 1.44 m above it). ``pitch_deg`` > 0 tilts the pair
    down; with ``stabilized`` the mast's pan-tilt head keeps that angle below the horizon along
    the heading whatever the rover's attitude (from its odometry / IMU), as rover masts point
    in a level site frame; false = fixed to the body. Ranges are depths along the optical axis;
    the 6 m default keeps sigma_z = z^2 sigma_d / (f B) under 5 cm and makes the far edge of the
    footprint a range limit rather than the image's top row, which grazes the ground and moves a
    lot when the rover rolls on a rock.

    ``pan_deg``: the mast head's pan angles (degrees from the heading, positive to the left) of
    the frames one local map is made of, captured in this order. ``[0]`` is one frame along the
    heading (the study's capture); rover navigation cameras on a pan-tilt mast image panoramas
    at a stop (MER Navcam, 45 degrees per frame, Maki et al. 2003 [P]), and ``[-72, -36, 0, 36,
    72]`` is a fan of five frames 36 degrees apart (9 degrees of overlap between neighbours, a
    choice made here), 189 degrees wide, four times the ground a single frame covers. The
    station spacing for the target overlap is computed for the whole fan.
    """

    mast_x_m: float = Field(0.35, ge=-5.0, le=5.0)
    mast_height_m: float = Field(1.04, gt=0.0, le=10.0)
    pitch_deg: float = Field(30.0, ge=-89.0, le=89.0)
    hfov_deg: float = Field(45.0, gt=1.0, lt=170.0)
    width_px: int = Field(640, ge=8, le=8192)
    height_px: int = Field(480, ge=8, le=8192)
    baseline_m: float = Field(0.20, gt=0.0, le=5.0)
    min_range_m: float = Field(0.5, gt=0.0, le=100.0)
    max_range_m: float = Field(6.0, gt=0.0, le=1000.0)
    sigma_disparity_px: float = Field(0.2, ge=0.0, le=10.0)
    disparity_step_px: float = Field(0.0625, ge=0.0, le=1.0)
    backend: Literal["embree", "bullet"] = "embree"
    noise: bool = True
    stabilized: bool = True
    pan_deg: list[float] = Field(default_factory=lambda: [0.0], min_length=1, max_length=12)

    @field_validator("pan_deg")
    @classmethod
    def _pans(cls, v: list[float]) -> list[float]:
        if any(not -180.0 <= p <= 180.0 for p in v):
            raise ValueError("each pan angle must lie in [-180, 180] degrees")
        if len(set(v)) != len(v):
            raise ValueError("pan angles must be distinct (a repeated frame adds nothing)")
        return v

    @model_validator(mode="after")
    def _ranges(self) -> "CameraConfig":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must be larger than min_range_m")
        return self


class LocalMapConfig(Strict):
    """Local maps and the stations where they are captured (``roversim.mapping``).

    ``target_overlap``: fraction of the 10 cm cells observed by local map k that map k-1 also
    observed, 0.7 as in the study (the cell size and the local elevation grid's per-cell
    highest point are constants of ``roversim.mapping.capture``). ``station_spacing_m``
    overrides the spacing computed for it.
    Stations are odometry distances, so with slip s the rover really moves (1 - s) of them;
    ``planning_slip`` is the slip the planner expects (unset: the slip model's nominal value,
    i.e. ``ratio``, the stochastic mean, ``slope_c`` on flat ground, or for terramechanics the
    soil's flat-ground steady-state slip of one wheel at the world's gravity,
    ``roversim.mapping.capture.nominal_slip``).
    """

    target_overlap: float = Field(0.7, gt=0.0, lt=1.0)
    station_spacing_m: Optional[float] = Field(None, gt=0.0, le=1000.0)
    planning_slip: Optional[float] = Field(None, ge=-0.5, le=0.9)


#: study keys a condition may not change: they set the enumeration every condition shares
CONDITION_FIXED_STUDY_KEYS: tuple[str, ...] = (
    "kind", "terrains", "stations_per_terrain", "errors_per_station", "shapes", "methods",
    "conditions", "reference_rates", "units_note", "compare_shapes")


class ConditionConfig(Strict):
    """One cell of a registration study's condition matrix (``study.conditions``): a ``name``,
    the scenario's ``terrain`` and ``camera`` sections changed by the keys given (merged into
    them, nested sections too, e.g. ``{site: surveyor_iii, ground: {type: fbm, rms_slope_deg:
    8}}``), the ``study`` section's per-trial keys likewise (``dims``, ``obstacle_min_height_m``,
    ``map_voxel_m``, ``yaw_errors_deg``, ``translation_error_m``, ``rocks_in_view``, ``overlap``,
    ``attitude``, ...; not the enumeration's keys, :data:`CONDITION_FIXED_STUDY_KEYS`), its own
    registration ``method`` (in a study of one method), and the shortcuts ``overlap`` and
    ``attitude`` (the same as ``study: {overlap: ...}``)."""

    name: str = Field(min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_.+-]+$")
    terrain: dict[str, Any] = Field(default_factory=dict)
    camera: dict[str, Any] = Field(default_factory=dict)
    study: dict[str, Any] = Field(default_factory=dict)
    method: Optional[str] = Field(None, min_length=1)
    overlap: Optional[float] = Field(None, gt=0.0, lt=1.0)
    attitude: Optional[Literal["level", "terrain"]] = None

    @field_validator("study")
    @classmethod
    def _study_keys(cls, v: dict[str, Any]) -> dict[str, Any]:
        fixed = [k for k in v if k in CONDITION_FIXED_STUDY_KEYS]
        if fixed:
            raise ValueError(f"a condition cannot change study.{fixed[0]} (it sets the trials "
                             f"every condition shares); fixed: {', '.join(CONDITION_FIXED_STUDY_KEYS)}")
        return v


class StudyConfig(Strict):
    """A Monte Carlo study (``roversim sweep``): what is drawn, how often, how it is scored.

    Trials are enumerated shape x terrain x station x initial error x method, method innermost,
    so every method sees identical trials. Terrain k has the same rock positions and sizes for
    every shape (paired comparison); only the shape changes. The local maps every method sees:
    ``obstacle_min_height_m`` > 0 keeps only the points that far above the local ground (3D;
    ``roversim.mapping.ground_filter``), ``map_voxel_m`` thins them to one random point per voxel
    (default: each method's own ``registration.voxel_m``), both done once per pair for every
    method; ``raw_maps: true`` instead hands each method the maps as captured (3D), so
    ``register()`` thins and filters them itself as the mapping pipeline does (the rock points
    then come from the raw maps: slower per trial, what a drive gets). ``attitude``: ``level`` stands the
    rover level at each station, ``terrain`` tilts it with the ground under its wheels
    (``roversim.experiments.pairs``). ``conditions``: a condition matrix, each condition a
    change of terrain, camera, per-trial study keys or method (:class:`ConditionConfig`),
    crossed with everything above (condition outermost); empty = the scenario's own terrain
    only. ``methods``: the presets of ``roversim.mapping.registration.presets`` (``study``,
    ``default``, a built-in method with an optional ``+grid`` / ``+fpfh_fgr``, or a user's plugin
    ``package.module:function[+grid]`` or entry point name). ``rocks_in_view``: instead of the
    site's field, exactly this many rocks (sizes, heights and shapes drawn as the site's) placed
    uniformly where both stations' flat-ground footprints overlap (3D). ``compare_shapes``: the
    two shapes whose paired difference (first minus second, stations resampled) the report
    plots (default: the first two of ``shapes``; every pair is in ``summary.json``).
    """

    kind: Literal["registration", "traversal", "slope"] = "registration"
    dims: Literal["2d", "3d"] = "3d"
    terrains: int = Field(50, ge=1, le=100000)
    stations_per_terrain: int = Field(1, ge=1, le=10000)
    errors_per_station: int = Field(50, ge=1, le=100000)
    shapes: list[str] = Field(default_factory=lambda: ["prism3", "cylinder", "irregular"], min_length=1)
    methods: list[str] = Field(default_factory=lambda: ["overlap_icp"], min_length=1)
    yaw_errors_deg: list[float] = Field(default_factory=lambda: [-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0],
                                        min_length=1)
    translation_error_m: float = Field(0.5, ge=0.0, le=10.0)
    overlap: float = Field(0.7, gt=0.0, lt=1.0)
    attitude: Literal["level", "terrain"] = "level"
    conditions: list[ConditionConfig] = Field(default_factory=list)
    scan_height_m: float = Field(0.1, gt=0.0, le=10.0)
    scan_rays: int = Field(1440, ge=16, le=100000)
    scan_max_range_m: float = Field(10.0, gt=0.0, le=1000.0)
    obstacle_min_height_m: float = Field(0.0, ge=0.0, le=5.0)
    map_voxel_m: Optional[float] = Field(None, ge=0.0, le=5.0)
    raw_maps: bool = False
    rocks_in_view: Optional[int] = Field(None, ge=1, le=1000)
    compare_shapes: Optional[tuple[str, str]] = None
    units_note: str = ""
    reference_rates: dict[str, float] = Field(default_factory=dict)

    @field_validator("shapes")
    @classmethod
    def _shapes(cls, v: list[str]) -> list[str]:
        return TerrainConfig._shapes(v)

    @field_validator("compare_shapes")
    @classmethod
    def _compare(cls, v: tuple[str, str] | None) -> tuple[str, str] | None:
        if v is not None:
            TerrainConfig._shapes(list(v))
        return v

    @field_validator("yaw_errors_deg")
    @classmethod
    def _yaws(cls, v: list[float]) -> list[float]:
        if any(abs(x) > 180.0 for x in v):
            raise ValueError("yaw errors must lie in [-180, 180] degrees")
        return v

    @field_validator("conditions")
    @classmethod
    def _conditions(cls, v: list[ConditionConfig]) -> list[ConditionConfig]:
        names = [c.name for c in v]
        if len(set(names)) != len(names):
            raise ValueError("two conditions share a name")
        return v


class RoverConfig(Strict):
    """The rover (``roversim.rover``, ``docs/rover.md``): model, drive limits, hazard limits.

    ``urdf``: null (the default) is the packaged model of ``suspension``; a
    path is absolute, else relative to the scenario file's folder, else to the working
    directory (``roversim.rover.rover.resolve_urdf``). ``suspension``: ``rigid`` (the default,
    ``roversim/assets/rover/rover.urdf``) or ``rocker_bogie`` (``rover_rocker_bogie.urdf``: a
    passive rocker-bogie with a differential, ``docs/rover.md``); it only picks the packaged
    model, so an explicit ``urdf`` wins over it (a rocker-bogie URDF of one's own gets its
    differential from its ``rocker_left``/``rocker_right`` joints either way). A real rover
    drives at a few centimetres per second (Yutu about 0.055 m/s [E]); the limits here bound
    every command. ``wheel_friction`` is the tyre's Coulomb coefficient on rock, and on the
    ground too under the prescribed slip models (about tan 40 deg for regolith's internal
    friction angle [E]); under ``slip.model: terramechanics`` the soil's own shear strength
    replaces it on the ground. ``motor``: the wheel drives, a named motor and gear
    (``roversim.terramechanics.motor``: stall torque, no-load speed, reflected inertia);
    ``grouser_height_m``: grousers on the tyres (terramechanics only: a larger shear radius).
    ``payload_kg``: mass added to the chassis, spread like the chassis (wheel load studies).
    Tip-over: roll or pitch beyond ``tip_over_deg``; stuck: less than
    ``roversim.rover.hazards.STUCK_PROGRESS_FRACTION`` of the wheels' travel made good over
    ``stuck_window_s``. The PyBullet solver settings applied when the rover is
    created are constants of ``roversim.rover.rover`` (``PHYSICS_*``).
    """

    urdf: Optional[str] = None
    suspension: Literal["rigid", "rocker_bogie"] = "rigid"
    max_speed_mps: float = Field(0.3, gt=0.0, le=5.0)
    wheel_friction: float = Field(0.8, gt=0.0, le=3.0)
    motor: Literal[MOTOR_NAMES] = "dc25_gear400"  # type: ignore[valid-type]
    grouser_height_m: float = Field(0.0, ge=0.0, le=0.1)
    payload_kg: float = Field(0.0, ge=0.0, le=1000.0)
    tip_over_deg: float = Field(45.0, gt=0.0, lt=90.0)
    stuck_window_s: float = Field(10.0, gt=0.0, le=3600.0)


class DriveConfig(Strict):
    """A straight drive (``roversim drive``): how far, how fast, where it starts.

    Distances are odometry distances (what the rover believes). ``stations_m``: odometry
    distances where the rover stops, settles ``settle_s`` and is observed (e.g. a depth
    capture). The start pose is drawn from the seed unless ``start_xy_m`` / ``start_yaw_deg`` are
    given: inside the field, 2 m from its edges, with no rock taller than 0.25 m (under the
    0.30 m ground clearance) in the corridor the rover will sweep (``roversim.rover.start``
    constants). The drive gives up after ``roversim.rover.drive.TIMEOUT_FACTOR`` times the
    nominal duration; the controller's rate and heading gain are constants of
    ``roversim.rover.rover`` / ``roversim.rover.drive`` too.
    """

    distance_m: float = Field(30.0, gt=0.0, le=10000.0)
    speed_mps: float = Field(0.1, gt=0.0, le=5.0)
    heading_hold: bool = True
    settle_s: float = Field(1.0, ge=0.0, le=60.0)
    stations_m: list[float] = Field(default_factory=list)
    start_xy_m: Optional[tuple[float, float]] = None
    start_yaw_deg: Optional[float] = Field(None, ge=-360.0, le=360.0)

    @field_validator("stations_m")
    @classmethod
    def _stations(cls, v: list[float]) -> list[float]:
        if any(not (x >= 0.0) for x in v):
            raise ValueError("station distances must be >= 0 m")
        return sorted(v)


class SoilConfig(Strict):
    """The soil under ``slip.model: terramechanics`` (``roversim.terramechanics.soil``): a
    named ``preset`` (``lunar_regolith``, ``lrv_design``, ``toyoura_sand``; values and sources
    in that module) with any of its parameters replaced: Bekker ``n``, ``k_c`` (N/m^(n+1)),
    ``k_phi`` (N/m^(n+2)); Mohr-Coulomb ``c_pa``, ``phi_deg``; Janosi shear moduli ``k_x``,
    ``k_y`` (m) and their growth with slip angle ``k_x1``, ``k_y1`` (m/rad); Wong-Reece peak
    angle ``a0``, ``a1``; ``rebound`` (exit-angle ratio, 0 = no rear contact); ``n1`` (slip
    dependence of n)."""

    preset: Literal[SOIL_NAMES] = "lunar_regolith"  # type: ignore[valid-type]
    n: Optional[float] = Field(None, ge=0.1, le=3.0)
    k_c: Optional[float] = Field(None, ge=-1e7, le=1e9)
    k_phi: Optional[float] = Field(None, ge=0.0, le=1e10)
    c_pa: Optional[float] = Field(None, ge=0.0, le=1e6)
    phi_deg: Optional[float] = Field(None, ge=0.0, le=60.0)
    k_x: Optional[float] = Field(None, ge=1e-5, le=1.0)
    k_y: Optional[float] = Field(None, ge=1e-5, le=1.0)
    k_x1: Optional[float] = Field(None, ge=0.0, le=1.0)
    k_y1: Optional[float] = Field(None, ge=0.0, le=1.0)
    a0: Optional[float] = Field(None, ge=0.0, le=1.0)
    a1: Optional[float] = Field(None, ge=0.0, le=1.0)
    rebound: Optional[float] = Field(None, ge=0.0, le=1.0)
    n1: Optional[float] = Field(None, ge=0.0, le=2.0)

    @model_validator(mode="before")
    @classmethod
    def _preset_name(cls, v: Any) -> Any:
        """A bare string is a preset name."""
        return {"preset": v} if isinstance(v, str) else v

    def overrides(self) -> dict[str, float]:
        """The parameters set here (replacing the preset's)."""
        return {k: v for k, v in self.model_dump().items() if k != "preset" and v is not None}


class SlipConfig(Strict):
    """Wheel slip s = 1 - v / (r omega) (``roversim.rover.slip``).

    ``none``: s = 0. ``constant``: s = ``ratio``. ``stochastic``: s redrawn every ``segment_m``
    of wheel travel from ``distribution`` (normal(mean, std) or uniform(low, high)), clipped to
    [low, high]. ``slope``: BenchNav (Endo, Honda & Ishigami 2024) [S]
    s = a 1e-3 |phi|^n + c uphill, -a 1e-3 |phi|^n + c downhill, phi the slope along the
    direction of travel in degrees, plus normal noise (``slope_noise_std``, redrawn every
    ``segment_m``), clipped to [-1, 1]; BenchNav draws a in [1, 9], n in [1.4, 2.0],
    c in [0, 0.1]. Flat firm ground slips 0-5 %, flat loose 5-15 % [E]; the default 0.1 is
    loose flat regolith. ``lateral_slip_deg``: every wheel's rolling direction is turned by this
    slip angle, unseen by the steering encoders (the rover crabs sideways, positive to its left).
    ``yaw_drift_dslip``: left wheels slip s + d/2, right wheels s - d/2, unseen by the encoders;
    positive d turns the rover to its left. These five models prescribe slip.

    ``terramechanics`` is physics instead: the wheels sink into ``soil`` and the Bekker /
    Wong-Reece / Janosi rigid-wheel model gives their load, traction, resisting torque and
    lateral force every physics step (``roversim.rover.soil_contact``); slip is then an output
    that depends on slope, load, soil and motors, and the keys above except ``soil`` are unused.
    """

    model: Literal["none", "constant", "stochastic", "slope", "terramechanics"] = "constant"
    ratio: float = Field(0.1, ge=-1.0, le=1.0)
    distribution: Literal["normal", "uniform"] = "normal"
    mean: float = Field(0.1, ge=-1.0, le=1.0)
    std: float = Field(0.05, ge=0.0, le=1.0)
    low: float = Field(0.0, ge=-1.0, le=1.0)
    high: float = Field(0.5, ge=-1.0, le=1.0)
    segment_m: float = Field(1.0, gt=0.0, le=10000.0)
    slope_a: float = Field(1.0, ge=0.0, le=100.0)
    slope_n: float = Field(2.0, gt=0.0, le=5.0)
    slope_c: float = Field(0.1, ge=-1.0, le=1.0)
    slope_noise_std: float = Field(0.05, ge=0.0, le=1.0)
    lateral_slip_deg: float = Field(0.0, ge=-45.0, le=45.0)
    yaw_drift_dslip: float = Field(0.0, ge=-1.0, le=1.0)
    soil: SoilConfig = Field(default_factory=SoilConfig)

    @field_validator("soil", mode="before")
    @classmethod
    def _soil_name(cls, v: Any) -> Any:
        """``soil: toyoura_sand`` is ``soil: {preset: toyoura_sand}``."""
        return {"preset": v} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _bounds(self) -> "SlipConfig":
        if self.high < self.low:
            raise ValueError("high must be >= low")
        return self


class OdometryConfig(Strict):
    """Dead reckoning (``roversim.rover.odometry``).

    Position from the drive encoders (scaled by 1 + ``encoder_scale_error``) and the steering
    set-points; heading from the wheel speeds or from a yaw gyro with a constant bias
    (``gyro_bias_rad_s``) and white rate noise of density ``gyro_noise_rad_s_rthz``
    (rad/s/sqrt(Hz), i.e. angle random walk in rad/sqrt(s)). Roll and pitch come from an ideal
    inclinometer (the true attitude). The gyro defaults are a tactical-grade IMU of the kind MER
    carried (LN-200 class: bias about 1 deg/h = 4.8e-6 rad/s, angle random walk about
    0.07 deg/sqrt(h) = 2e-5 rad/sqrt(s)) [E]; rocks turn the chassis in ways the wheels
    cannot see, so heading from the wheels alone drifts by degrees over a rock field.
    """

    encoder_scale_error: float = Field(0.0, ge=-0.5, le=0.5)
    heading_source: Literal["wheels", "gyro"] = "gyro"
    gyro_bias_rad_s: float = Field(4.8e-6, ge=-1.0, le=1.0)
    gyro_noise_rad_s_rthz: float = Field(2.0e-5, ge=0.0, le=1.0)


class GridInitConfig(Strict):
    """The grid-search initialiser (``initializer: grid``, ``roversim.mapping.registration.
    global_init``): the yaw range and shift window it searches and how many candidates it hands
    to the refinement (each refined; the one with the most inliers wins). Its cell sizes and yaw
    steps are constants of ``roversim.mapping.registration.api``."""

    yaw_range_deg: float = Field(35.0, ge=0.0, le=180.0)
    max_offset_m: float = Field(1.0, ge=0.0, le=100.0)
    candidates: int = Field(1, ge=1, le=20)


class ObstacleConfig(Strict):
    """Which points the refinement uses (``roversim.mapping.ground_filter``), the one ground
    filter of registration and of the mapping pipeline: the raw maps' points more than
    ``min_height_m`` above the local ground, thinned to one random point per ``voxel_m``;
    ``min_height_m: 0`` refines on the whole (thinned) maps. ``ground``: the local ground is a
    trimmed plane fit per cell (``plane``, holds on slopes and crater walls), a low height
    quantile per cell taken as level (``quantile``, keeps more of each rock's base), or
    (``auto``) the quantile on level ground and the plane where the map's ground tilts by more
    than ``ground_filter.LEVEL_TILT_DEG``. The pipeline keeps odometry when a
    map has too few such points."""

    min_height_m: float = Field(0.04, ge=0.0, le=5.0)
    voxel_m: float = Field(0.01, ge=0.0, le=5.0)
    ground: Literal["auto", "plane", "quantile"] = "auto"


class StoppingConfig(Strict):
    """When the loops stop: ``max_iterations`` per ICP loop, ``max_rounds`` deletion rounds of
    overlap estimation, ``tolerance_m`` the largest point motion of a converged step."""

    max_iterations: int = Field(20, ge=1, le=10000)
    max_rounds: int = Field(12, ge=1, le=1000)
    tolerance_m: float = Field(5e-4, gt=0.0, le=1.0)


class RegistrationConfig(Strict):
    """Map-to-map registration (``roversim.mapping.registration``, ``docs/registration.md``).

    ``method``: icp (the study's point-to-point Besl-McKay ICP, k-d tree), overlap_icp (the
    study's iterative overlap estimation; ``inner`` picks its step, ``overlap_thresholds_m`` its
    shrinking deletion radii, ``register_full_first`` a first registration of the whole maps),
    trimmed_icp (Chetverikov 2002/2005), open3d_icp, gicp (small_gicp). ``initializer`` runs
    first: none, grid (yaw sweep of masked NCC of height grids, Padfield 2012; ``grid``) or
    fpfh_fgr. ``dof``: 2d = x, y, yaw (planar scans); 3d = x, y, z, yaw (maps levelled by
    gravity); 6dof = full. ``voxel_m`` thins each map to one random point per voxel (0 = keep
    all). ``obstacles``: the points the refinement uses. ``weighting: stereo`` weights icp /
    overlap_icp pairs by ``1 / (sigma_s^2 + sigma_t^2 + floor^2)`` when the caller passes the
    maps' error model (``register(..., sigma=PointSigma)``; the pipeline does). Named presets
    (the study's own method, the baselines): ``roversim.mapping.registration.presets``.
    ``boundary: target_view`` refines on the source's rock points the target's camera could
    have seen (cut at each start pose and again at the refined pose), when the caller passes
    that view (``register(..., target_view=LocalMap.view)``; the pipeline and the studies do):
    a rock the target's range window or image edge cuts is whole in the source only (Turk &
    Levoy 1994's boundary rejection, with the camera's own window as the boundary). It halves
    the along-track bias of single pairs, raises their success on level ground and lowers the
    final error of drives over a range of slips (``docs/registration.md``; not at the default
    drive's own 10 %, where the uncut answers' backward slide cancels odometry's forward start),
    so it is the default; ``none`` refines on all of them. Without a view (a caller that passes
    none, a scan-to-map target) nothing is cut.
    ``rough_ground_deg``: when the target map's ground rolls by more than this (the median angle
    of its local ground planes from their median normal, ``ground_filter.ground_shape``: about
    0.2-0.3 deg on a plain or a uniform incline, 1.5-3 on fBm 3 deg, 5-10 on fBm 8 deg) and the
    ground filter is on, the refinement matches the maps' elevation models instead
    (``roversim.mapping.registration.surface_match``: rolling ground's relief constrains x, y
    and yaw, and removing it as "ground" throws that away); null = always ``method``.

    ``method`` may also name a user's callable (``docs/registration.md``, "Bring your own
    method"): ``package.module:function`` or the name of an entry point of group
    ``roversim.registration``; it is imported when the config is validated, so a spec that is
    malformed, a module that cannot be imported, a missing attribute or a non-callable fails
    here, naming the key.
    """

    method: str = "overlap_icp"
    initializer: Literal["none", "grid", "fpfh_fgr"] = "grid"
    inner: Literal["point_to_point", "point_to_plane", "gicp"] = "point_to_point"
    kernel: Literal["none", "tukey", "huber", "cauchy"] = "tukey"
    dof: Literal["2d", "3d", "6dof"] = "3d"
    voxel_m: float = Field(0.05, ge=0.0, le=5.0)
    overlap_thresholds_m: list[float] = Field(default_factory=lambda: [0.1, 0.05],
                                              min_length=1)
    register_full_first: bool = False
    weighting: Literal["none", "stereo"] = "stereo"
    boundary: Literal["none", "target_view"] = "target_view"
    rough_ground_deg: Optional[float] = Field(1.0, ge=0.0, le=90.0)
    grid: GridInitConfig = Field(default_factory=GridInitConfig)
    obstacles: ObstacleConfig = Field(default_factory=ObstacleConfig)
    stopping: StoppingConfig = Field(default_factory=StoppingConfig)

    @field_validator("method")
    @classmethod
    def _method(cls, v: str) -> str:
        """A built-in name, or a plugin that loads (:func:`roversim.plugins.load`)."""
        if v in REGISTRATION_METHODS:
            return v
        try:
            plugins.load(v, REGISTRATION_METHODS)
        except ConfigError as e:
            raise ValueError(f"{e.message}; allowed: {e.allowed}") from None
        return v

    @field_validator("overlap_thresholds_m")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        if any(not x > 0 for x in v):
            raise ValueError("every distance must be positive")
        return v


class GridMapConfig(Strict):
    """The global 2.5D elevation grid (``roversim.mapping.gridmap``): its cell size. The fusion
    gate, the per-cell measurement sigma and the scoring's samples per cell are constants of
    that module (``GATE_SIGMA``, ``POINT_SIGMA_M``, ``TRUTH_SAMPLES``)."""

    resolution_m: float = Field(0.1, gt=0.0, le=10.0)


class MapScoreConfig(Strict):
    """The map score of NASA's Lunar Autonomy Challenge (``roversim.mapping.map_score``) and
    the rock detection it scores (``roversim.mapping.rockmap``).

    ``area_m``: ``[xmin, xmax, ymin, ymax]`` in the world frame, the cells scored (unobserved
    ones count as wrong); unset: the area the local maps cover placed by the true poses.
    ``resolution_m``: the score's cells (15 cm as the challenge; 10 cm as the study's maps).
    ``tolerance_m``: a cell's elevation is right within this of the truth (the challenge's
    5 cm). ``rock_min_height_m``: a cell higher than this above the local ground (the median of
    its ``ground_block_m`` square) is flagged as rock. The true rock cells are those a rock of
    at least ``rock_min_diameter_m`` covers where it stands ``rock_min_height_m`` above the
    bare ground.
    """

    resolution_m: float = Field(0.15, gt=0.0, le=10.0)
    area_m: Optional[tuple[float, float, float, float]] = None
    tolerance_m: float = Field(0.05, gt=0.0, le=10.0)
    rock_min_height_m: float = Field(0.05, gt=0.0, le=10.0)
    rock_min_diameter_m: float = Field(0.1, ge=0.0, le=50.0)
    ground_block_m: float = Field(2.0, gt=0.0, le=100.0)

    @field_validator("area_m")
    @classmethod
    def _area(cls, v: Optional[tuple[float, float, float, float]], info: ValidationInfo
              ) -> Optional[tuple[float, float, float, float]]:
        if v is None:
            return v
        if not (v[0] < v[1] and v[2] < v[3]):
            raise ValueError("must be [xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax")
        res = info.data.get("resolution_m")
        if res:
            cells = (v[1] - v[0]) * (v[3] - v[2]) / res ** 2
            if cells > MAX_SCORE_CELLS:
                raise ValueError(f"with resolution_m {res:g} this is {cells:.3g} cells; at most "
                                 f"{MAX_SCORE_CELLS:.0e} (ten truth rays per cell)")
        return v


#: seeds are below it: they fit a signed 64-bit integer (CSV, JSON, NumPy int64 columns)
SEED_LIMIT = 2**63

#: the most cells a map score may have (its truth casts ten rays per cell)
MAX_SCORE_CELLS = 4e6


class MappingConfig(Strict):
    """The mapping pipeline (``roversim.mapping.pipeline``): when a registration is trusted and
    how it is fused with odometry. (Which points are registered: ``registration.obstacles``.)

    Corrections larger than ``max_correction_m`` / ``max_correction_deg`` or with an estimated
    overlap under ``min_overlap`` are rejected: the pair keeps the registration's start
    (odometry's increment; with ``slip_prior: online``, odometry scaled by the slip estimate).
    ``heading_from_odometry``: keep the gyro's heading increment, take the registration's
    translation. ``slip_prior``: ``online`` starts each registration from odometry scaled by an
    estimated slip (the planner's, then moved towards each accepted registration's) and gates
    the along-track correction by the implied slip being plausible
    (``roversim.mapping.pipeline``); ``none`` = raw odometry.
    """

    min_overlap: float = Field(0.3, ge=0.0, le=1.0)
    max_correction_m: float = Field(0.3, gt=0.0, le=100.0)
    max_correction_deg: float = Field(3.0, gt=0.0, le=180.0)
    heading_from_odometry: bool = True
    slip_prior: Literal["none", "online"] = "none"
    registration_target: Literal["previous", "window"] = "previous"
    window_maps: int = Field(3, ge=2, le=20)


class TraversalStudyConfig(Strict):
    """A traversal sweep (``study.kind: traversal``, ``roversim.experiments.traversal_trials``).

    ``axes``: scenario keys swept, each with its list of values; every combination (the first
    axis outermost) is driven with ``seeds`` seeds. Keys: any field of ``slip`` (e.g.
    ``slip.ratio`` for constant slip, ``slip.slope_a`` / ``slip.slope_c`` for the slope model),
    of ``odometry`` (``odometry.encoder_scale_error``, ``odometry.gyro_bias_rad_s``,
    ``odometry.gyro_noise_rad_s_rthz``), nested ones (``slip.soil.preset``, ``slip.soil.c_pa``),
    ``terrain.site``, ``terrain.shape`` (one rock shape per field),
    ``terrain.ground.incline_deg`` (with ``terrain.ground.type: incline``; the drive climbs
    straight up it when ``strip_width_m`` is set) and ``rover.payload_kg``. Seed k is the same
    field, start and sensor noise for every combination (a paired comparison). ``methods``:
    ``none`` (odometry only), ``default`` (the scenario's ``registration`` section), ``study``,
    or a registration method with an optional initialiser (``gicp``, ``overlap_icp+grid``), or a
    user's plugin (``package.module:function``, optionally ``+grid``, or an entry point's name of
    group ``roversim.registration``); all register the same drive; a ``@window`` suffix
    (``default@window``) registers each map onto the last ``mapping.window_maps`` maps instead
    of the previous one (scan-to-map). ``distance_m`` overrides
    ``drive.distance_m``. ``strip_width_m``: draw rocks only on a strip this wide along the
    path (the drive starts heading +x; the strip runs the drive's length plus margins and 1.5
    ``camera.max_range_m`` ahead), so a field takes milliseconds instead of a 100 m x 100 m one;
    null keeps ``terrain.area_m`` and a drawn heading.
    """

    axes: dict[str, list[Any]] = Field(default_factory=dict)
    seeds: int = Field(20, ge=1, le=100000)
    methods: list[str] = Field(default_factory=lambda: ["none", "default"], min_length=1)
    distance_m: Optional[float] = Field(None, gt=0.0, le=10000.0)
    strip_width_m: Optional[float] = Field(14.0, gt=2.0, le=10000.0)

    @field_validator("axes")
    @classmethod
    def _axes(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for k, vals in v.items():
            if not vals:
                raise ValueError(f"axis {k!r} has no values")
            if len(set(map(repr, vals))) != len(vals):
                raise ValueError(f"axis {k!r} repeats a value")
        return v

    @field_validator("methods")
    @classmethod
    def _methods(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a method is listed twice")
        return v


class SlopeStudyConfig(Strict):
    """A slope sweep (``study.kind: slope``, ``roversim.experiments.slope_trials``): the rover
    drives ``distance_m`` of odometry straight up a uniform incline (``terrain.ground.type:
    incline``, no rocks) under ``slip.model: terramechanics``, for every slope of
    ``slopes_deg`` x soil preset of ``soils`` x chassis payload of ``payloads_kg`` (added to
    ``rover.payload_kg``), ``seeds`` times each. Seed k draws the fbm relief of rms slope
    ``relief_rms_slope_deg`` on top of the incline (the same relief in every cell: common random
    numbers). The steady-state slip is measured over the odometry after ``startup_m`` (the
    start-up: speed ramp and sinkage transient excluded)."""

    slopes_deg: list[float] = Field(default_factory=lambda: [0.0, 5.0, 10.0, 15.0, 20.0, 25.0],
                                    min_length=1)
    soils: list[Literal[SOIL_NAMES]] = Field(  # type: ignore[valid-type]
        default_factory=lambda: list(SOIL_NAMES), min_length=1)
    payloads_kg: list[float] = Field(default_factory=lambda: [0.0, 80.0], min_length=1)
    seeds: int = Field(4, ge=1, le=10000)
    distance_m: float = Field(4.0, gt=0.0, le=1000.0)
    startup_m: float = Field(1.0, ge=0.0, le=1000.0)
    relief_rms_slope_deg: float = Field(1.5, ge=0.0, le=10.0)
    strip_width_m: float = Field(6.0, ge=5.0, le=1000.0)

    @field_validator("slopes_deg")
    @classmethod
    def _slopes(cls, v: list[float]) -> list[float]:
        if any(not (0.0 <= x <= 40.0) for x in v):
            raise ValueError("slopes must lie in [0, 40] deg")
        if len(set(v)) != len(v):
            raise ValueError("a slope is listed twice")
        return v

    @field_validator("payloads_kg")
    @classmethod
    def _payloads(cls, v: list[float]) -> list[float]:
        if any(not (0.0 <= x <= 1000.0) for x in v):
            raise ValueError("payloads must lie in [0, 1000] kg")
        if len(set(v)) != len(v):
            raise ValueError("a payload is listed twice")
        return v

    @field_validator("soils")
    @classmethod
    def _soils(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a soil is listed twice")
        return v

    @model_validator(mode="after")
    def _window(self) -> "SlopeStudyConfig":
        if self.startup_m >= self.distance_m:
            raise ValueError("startup_m must be shorter than distance_m")
        return self


class Scenario(Strict):
    """A whole scenario. Sections are added by the components that read them."""

    _source: str = PrivateAttr("(scenario)")

    name: str = "default"
    seed: int = Field(0, ge=0, lt=SEED_LIMIT)
    terrain: TerrainConfig = Field(default_factory=TerrainConfig)
    world: WorldConfig = Field(default_factory=WorldConfig)
    traversal_study: TraversalStudyConfig = Field(default_factory=TraversalStudyConfig)
    slope_study: SlopeStudyConfig = Field(default_factory=SlopeStudyConfig)
    registration: RegistrationConfig = Field(default_factory=RegistrationConfig)
    gridmap: GridMapConfig = Field(default_factory=GridMapConfig)
    map_score: MapScoreConfig = Field(default_factory=MapScoreConfig)
    mapping: MappingConfig = Field(default_factory=MappingConfig)
    rover: RoverConfig = Field(default_factory=RoverConfig)
    drive: DriveConfig = Field(default_factory=DriveConfig)
    slip: SlipConfig = Field(default_factory=SlipConfig)
    odometry: OdometryConfig = Field(default_factory=OdometryConfig)
    study: StudyConfig = Field(default_factory=StudyConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    localmap: LocalMapConfig = Field(default_factory=LocalMapConfig)


# --------------------------------------------------------------------------------------------
# loading


def _unwrap(ann: Any, index: bool) -> Any:
    """The model an annotation holds: through ``Optional``/unions, and into a list's item type
    when the key path's next part is an index."""
    for _ in range(4):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        origin = typing.get_origin(ann)
        if origin in (list, tuple, typing.Union, types.UnionType) and args:
            if origin in (list, tuple) and not index:
                return ann
            ann = args[0]
        else:
            break
    return ann


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> str | None:
    """The keys allowed at ``loc`` (for an unknown-key message; a list item's by its index)."""
    cur: Any = model
    for k, part in enumerate(loc[:-1]):
        if isinstance(part, int):
            continue  # a list's item: the annotation was unwrapped into it
        if isinstance(cur, type) and issubclass(cur, BaseModel) and part in cur.model_fields:
            cur = _unwrap(cur.model_fields[part].annotation, isinstance(loc[k + 1], int))
        else:
            return None
    if isinstance(cur, type) and issubclass(cur, BaseModel):
        return ", ".join(cur.model_fields)
    return None


def first_error(exc: ValidationError, model: type[BaseModel], file: str | None = None,
                prefix: str = "") -> ConfigError:
    """The first problem of a validation of ``model`` as one ConfigError line: the key path
    (after ``prefix``, e.g. ``study.conditions.rough.terrain.``), what is wrong, what is allowed."""
    err = exc.errors()[0]
    loc = tuple(err.get("loc", ()))
    key = prefix + ".".join(str(p) for p in loc) or "(top level)"
    value = err.get("input")
    if err["type"] == "extra_forbidden":
        return ConfigError("unknown key", file=file, key=key, allowed=_allowed_keys(model, loc))
    msg = err.get("msg", "invalid value")
    msg = msg.removeprefix("Value error, ")
    if isinstance(value, str) and err["type"] in ("float_type", "int_type", "bool_type"):
        msg += ", not text: write it without quotes"
    if isinstance(value, dict):
        value = None
    return ConfigError(msg, file=file, key=key, value=value)


class _UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key written twice in one mapping (YAML would keep the
    last silently, so a scenario would not say what it runs)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, (str, int, float, bool)):
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"the key {key!r} is written twice in one section",
                        key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 (PyYAML) reads an exponent without a decimal point (``1e-3``, ``5E2``) as text; YAML
# 1.2 and every user read it as a number, so the scenario loader does too (numbers given as text
# are refused: see :func:`load_scenario`)
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, turning every I/O or syntax problem into one ConfigError line."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError("is a folder, not a YAML file", file=str(p))
    if not p.is_file():
        raise ConfigError("file not found", file=str(p))
    try:
        data = yaml.load(p.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)  # a SafeLoader
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"malformed YAML at {where}: {problem}", file=str(p)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"cannot read file: {e}", file=str(p)) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("a scenario must be a YAML mapping of keys", file=str(p),
                          value=type(data).__name__)
    return data


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``dotted == 'a.b'``, creating sections as needed."""
    parts = dotted.split(".")
    cur = data
    for part in parts[:-1]:
        nxt = cur.get(part)
        if not isinstance(nxt, dict):
            nxt = {}
            cur[part] = nxt
        cur = nxt
    cur[parts[-1]] = value


def scenario_file(path: str | Path | None) -> Path:
    """The file a scenario argument names: None is the packaged default; an existing file is
    itself; else a shipped scenario's name (``study_table1`` or ``study_table1.yaml``). Anything
    else is a ConfigError (never a silent fallback to the defaults)."""

    if path is None:
        return resources.default_scenario()
    p = Path(path)
    if p.exists():
        return p
    name = resources.shipped_scenario_name(str(path))
    if name is not None:
        return resources.scenario_path(name)
    raise ConfigError("file not found and not a shipped scenario", file=str(path),
                      allowed="a YAML file or a shipped scenario name ("
                      + ", ".join(resources.shipped_scenarios()) + "; `roversim scenarios`)")


def _check_plain(node: Any, file: str, key: str = "") -> None:
    """Refuse a YAML value that is no number, text, true/false, null, list or mapping (a date,
    binary data) and a key that is not text, naming the key."""
    if isinstance(node, dict):
        for k, v in node.items():
            if not isinstance(k, (str, int, float, bool)) and k is not None:
                raise ConfigError("a key must be a name", file=file, key=key or "(top level)",
                                  value=str(k))
            _check_plain(v, file, f"{key}.{k}" if key else str(k))
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            _check_plain(v, file, f"{key}.{i}")
    elif not (node is None or isinstance(node, (str, int, float, bool))):
        raise ConfigError(f"a {type(node).__name__} is not a value a scenario takes (a number, "
                          "text, true/false, a list or a mapping)", file=file, key=key,
                          value=str(node))


def load_scenario(path: str | Path | None = None,
                  overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a scenario (a file, a shipped scenario's name, or None for the packaged default,
    see :func:`scenario_file`) and apply dotted overrides.

    Overrides come from command-line flags, e.g. ``{"terrain.site": "surveyor_i", "seed": 3}``.
    """
    p = scenario_file(path)
    data = read_yaml(p)
    for k, v in (overrides or {}).items():
        if v is not None:  # a NumPy value (np.float64, an array) as the number or list it holds
            numpy_value = type(v).__module__ == "numpy" and hasattr(v, "tolist")
            set_dotted(data, k, v.tolist() if numpy_value else v)
    _check_plain(data, str(p))
    text = json.dumps(data)
    try:
        # strict, as JSON: a number given as text ("10"), a boolean for a number or a number
        # for a boolean is refused rather than converted; a YAML list fills a tuple
        scen = Scenario.model_validate_json(text, strict=True)
    except ValidationError as e:
        err = first_error(e, Scenario, str(p))
        given = {k for k, v in (overrides or {}).items() if v is not None}
        if any(err.key == g or err.key.startswith(g + ".") for g in given):
            # the bad value came from a flag or a Python caller's override, not from the file
            err = ConfigError(str(err).split(": ", 2)[-1], file="command line", key=err.key)
        raise err from None
    given = {k for k, v in (overrides or {}).items() if v is not None}
    _check_across(scen, str(p), given)
    scen._source = str(p)  # type: ignore[attr-defined]
    csv_path = scen.terrain.rocks_csv
    if csv_path and not Path(csv_path).is_absolute():
        # read where the size estimate and the docs look: a file's path beside the scenario
        # (else the working folder), a flag's in the working folder
        at = Path.cwd() / csv_path if "terrain.rocks_csv" in given else resolve_path(scen, csv_path)
        scen.terrain = scen.terrain.model_copy(update={"rocks_csv": str(at)})
    return scen


def _check_across(scen: Scenario, file: str, given: set[str]) -> None:
    """Rules between sections that no single key states (``given``: the overridden keys)."""
    d = scen.drive
    past = [x for x in d.stations_m if x > d.distance_m]
    if past:
        end = "from the command line" if "drive.distance_m" in given else "drive.distance_m"
        raise ConfigError(f"station {past[0]:g} m lies past the drive's end ({d.distance_m:g} m, "
                          f"{end})", file=file, key="drive.stations_m", value=list(d.stations_m),
                          allowed=f"distances in [0, {d.distance_m:g}] m")
    s = scen.study
    if scen.registration.dof == "2d" and not (s.kind == "registration" and s.dims == "2d"):
        key = "registration.dof"
        raise ConfigError("registers planar scans (x, y, yaw); this scenario's maps are 3-D",
                          file="command line" if key in given else file, key=key, value="2d",
                          allowed="3d or 6dof (planar scans: a registration study with "
                          "study.dims: 2d)")


def scenario_source(scen: Scenario) -> str:
    """The file a scenario came from (for error messages about paths inside it)."""
    return getattr(scen, "_source", "(scenario)")


def resolve_path(scen: Scenario, value: str) -> Path:
    """Resolve a path given in a scenario: relative to the scenario file's folder, then the CWD."""
    p = Path(value)
    if p.is_absolute():
        return p
    src = Path(scenario_source(scen))
    cand = src.parent / p
    return cand if cand.exists() else Path.cwd() / p
