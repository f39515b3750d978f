"""The detector's and tracker's configuration: every parameter named, with its unit.

A ``DetectorConfig`` is made of frozen sections, one per stage of a query:

- ``particles`` (``ParticleConfig``): the detection filter's particles, rounds and moves;
- ``frame`` (``FrameConfig``): the colour frame's preparation (white balance, smoothing);
- ``likelihood`` (``LikelihoodConfig``): the features, eq. 3's lambdas and eq. 5's weights;
- ``windows`` (``WindowConfig``): the window at a particle (size from depth, limits, parts);
- ``candidates`` (``CandidateConfig``): eq. 6's map, the boxes, their score and checks;
- ``calibration`` (``CalibrationConfig``): the per-object thresholds a calibration learnt;
- ``tracker`` (``TrackerConfig``): the tracker's own parameters (section 4.5);
- ``verifier`` (``VerifierConfig``): the ``extended`` method's verifier (ours, beyond the
  paper; off in the paper's methods).

``PRESETS`` holds the methods compared in the experiments. ``colour_only`` (the paper's
"previous method") is the *same code* as ``proposed`` with only the colour feature enabled;
the ablations switch one thing off each. ``extended`` (ours) is ``proposed`` with its
candidates scored by a verifier and, as a tracker, a wider diffusion, half its particles
predicted without the box motion and the window's quarter turn searched (the settings
measured in the follow loop); its ablations
use verifiers trained without one cue each, or in normal light only. ``with_overrides`` changes fields by their dotted
names (``"tracker.roi_margin"``). The evidence behind the defaults:
``docs/results/detector_config.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace

from pfmf.errors import InputError, UnknownNameError

#: the three features, in the order used everywhere (eq. 3: c, t, s)
FEATURES: tuple[str, ...] = ("colour", "texture", "depth")
RESAMPLERS: tuple[str, ...] = ("systematic", "residual")
PART_MATCHING: tuple[str, ...] = ("best", "layout")
TRACKER_WHITE_BALANCE: tuple[str, ...] = ("initial", "frame")


@dataclass(frozen=True)
class ParticleConfig:
    """The detection filter (``detector.detect``): rounds of weighting, resampling and an
    annealed diffusion. Resampling is a mixture (our choice): ``local_fraction`` of the slots
    are resampled inside the particle's own image cell and ``uniform_fraction`` of the
    particles re-drawn over the image, so that every mode, a second instance or object
    included, keeps particles."""

    n_particles: int = 200
    """Particles per detection query (count)."""
    n_iterations: int = 5
    """Rounds of weighting, resampling and diffusion per detection query (count)."""
    resampling: str = "systematic"
    """Resampling scheme of detection and tracking, one of ``RESAMPLERS`` (name)."""
    diffusion_px: float = 24.0
    """Std of the Gaussian diffusion after the first round (pixels)."""
    diffusion_final_px: float = 4.0
    """Std of the diffusion after the last round, geometric in between (pixels)."""
    uniform_fraction: float = 0.15
    """Particles re-drawn uniformly over the image after each resampling (fraction, [0, 1))."""
    local_fraction: float = 0.5
    """Resampled particles drawn inside their own image cell (fraction, in [0, 1])."""
    mode_cell_px: int = 80
    """Side of the square image cells of the local resampling (pixels)."""

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise InputError(f"particles.n_particles must be at least 1, got {self.n_particles}")
        if self.n_iterations < 1:
            raise InputError(f"particles.n_iterations must be at least 1, got "
                             f"{self.n_iterations}")
        if self.resampling not in RESAMPLERS:
            raise UnknownNameError("resampling scheme", self.resampling, RESAMPLERS)
        if self.diffusion_px < 0 or self.diffusion_final_px < 0:
            raise InputError(f"particles.diffusion_px ({self.diffusion_px}) and "
                             f"diffusion_final_px ({self.diffusion_final_px}) must be >= 0 "
                             "pixels")
        if not 0 <= self.uniform_fraction < 1:
            raise InputError(f"particles.uniform_fraction must be in [0, 1), got "
                             f"{self.uniform_fraction}")
        if not 0 <= self.local_fraction <= 1 or self.mode_cell_px < 1:
            raise InputError(f"particles.local_fraction must be in [0, 1] "
                             f"({self.local_fraction}) and mode_cell_px >= 1 "
                             f"({self.mode_cell_px})")


@dataclass(frozen=True)
class FrameConfig:
    """The colour frame before any feature (``detector.frame_input``), not in the paper.

    White-patch colour constancy (``detector.white_balance``): the frame stretched so that its
    brightest white point reaches 255 and, when its channels' white points differ enough to
    show a colour cast, each channel stretched to its own; white points closer than
    ``white_balance_ratio_from`` are the normal lamps' own tint, under which the references
    were learnt. Then a Gaussian smoothing of the colour frame before its HS histogram: a
    dark frame's sensor noise scatters hue, and smoothed after the stretch the hue keeps its
    resolution. Evidence: ``docs/results/white_balance.md``."""

    white_balance: bool = True
    """White-patch colour constancy before the features (False: the raw frame, the paper)."""
    white_point_percentile: float = 99.9
    """Percentile of a channel's values taken as its white point (percent, in (0, 100])."""
    white_balance_max_gain: float = 64.0
    """Largest gain white balance applies to a channel (factor, >= 1)."""
    white_balance_ratio_from: float = 2.0
    """White points differing by less than this get the common stretch only (factor, >= 1)."""
    white_balance_ratio_full: float = 2.5
    """White points differing by this or more are equalised fully; log-graded below (factor)."""
    colour_smooth_px: float = 1.0
    """Std of the smoothing of the balanced colour frame (pixels; 0: none, the paper)."""

    def __post_init__(self) -> None:
        if not self.colour_smooth_px >= 0:
            raise InputError(f"frame.colour_smooth_px must be >= 0 pixels, got "
                             f"{self.colour_smooth_px}")
        if not 1 <= self.white_balance_ratio_from <= self.white_balance_ratio_full:
            raise InputError(f"need 1 <= frame.white_balance_ratio_from "
                             f"({self.white_balance_ratio_from}) <= white_balance_ratio_full "
                             f"({self.white_balance_ratio_full})")
        if not 0 < self.white_point_percentile <= 100 or not self.white_balance_max_gain >= 1:
            raise InputError(f"frame.white_point_percentile must be in (0, 100] "
                             f"({self.white_point_percentile}) and white_balance_max_gain >= 1 "
                             f"({self.white_balance_max_gain})")


@dataclass(frozen=True)
class LikelihoodConfig:
    """Eq. 3's likelihood over the enabled features and eq. 5's feature weights
    (``detector.likelihood``)."""

    features: tuple[str, ...] = FEATURES
    """Features enabled, a non-empty subset of ``FEATURES`` (names)."""
    lambda_colour: float = 8.0
    """lambda_c of eq. 3: scale of the squared colour distance (dimensionless, > 0)."""
    lambda_texture: float = 8.0
    """lambda_t of eq. 3: scale of the squared texture distance (dimensionless, > 0)."""
    lambda_depth: float = 8.0
    """lambda_s of eq. 3: scale of the squared depth distance (dimensionless, > 0)."""
    adaptive_weights: bool = True
    """Eq. 5 weights recomputed every round and frame (False: every weight fixed to 1)."""
    scene_weights: bool = True
    """``detect_many``: eq. 5 over every queried object's particles (False: each one's own)."""

    def __post_init__(self) -> None:
        if not self.features:
            raise InputError(f"at least one feature must be enabled; valid features: "
                             f"{', '.join(FEATURES)}")
        for f in self.features:
            if f not in FEATURES:
                raise UnknownNameError("feature", f, FEATURES)
        if len(set(self.features)) != len(self.features):
            raise InputError(f"likelihood.features lists a feature twice: {self.features}")
        if min(self.lambda_colour, self.lambda_texture, self.lambda_depth) <= 0:
            raise InputError(f"likelihood lambdas must be > 0, got {self.lambdas}")

    @property
    def lambdas(self) -> dict[str, float]:
        """Feature -> lambda of eq. 3."""
        return {"colour": self.lambda_colour, "texture": self.lambda_texture,
                "depth": self.lambda_depth}


@dataclass(frozen=True)
class WindowConfig:
    """The window a particle is evaluated with (section 4.2, ``detector.likelihood``).

    With ``depth_window`` its size is f * size_m / z at the depth nearest the particle;
    without, every reference scale is tried at each particle and the best kept (the
    fixed-scale baseline). With ``use_parts``, ``part_matching`` "best" matches a half-size
    window at the particle against every part reference and keeps the smallest distance of
    whole and parts (a part alone can match); "layout" matches each grid part of the
    particle's window against the same part of the same view and keeps, per view, the root
    mean square of the whole's and the parts' distances (the arrangement must match too)."""

    depth_window: bool = True
    """Window size from the depth at the particle (False: search every reference scale)."""
    depth_search_radius_px: int = 6
    """Half-size of the search for a valid depth when the particle's pixel has none (pixels)."""
    min_window_px: int = 12
    """Smallest window side (pixels)."""
    max_window_px: int = 320
    """Largest window side (pixels)."""
    use_parts: bool = True
    """Also match part windows against the model's part references (False: whole only)."""
    part_matching: str = "best"
    """How parts are matched with ``use_parts``, one of ``PART_MATCHING`` (name)."""

    def __post_init__(self) -> None:
        if not 1 <= self.min_window_px <= self.max_window_px:
            raise InputError(f"need 1 <= windows.min_window_px ({self.min_window_px}) <= "
                             f"max_window_px ({self.max_window_px})")
        if self.depth_search_radius_px < 0:
            raise InputError(f"windows.depth_search_radius_px must be >= 0, got "
                             f"{self.depth_search_radius_px}")
        if self.part_matching not in PART_MATCHING:
            raise UnknownNameError("part matching", self.part_matching, PART_MATCHING)


@dataclass(frozen=True)
class CandidateConfig:
    """Eq. 6's probability map, the candidate boxes, their score and the checks that drop one
    (section 4.4, ``detector.candidates``).

    Each particle of the rounds from ``map_first_iteration`` on adds to the map over the
    central ``map_support`` of its window; with ``map_density_prior`` c the sum at a pixel is
    divided by (the number of supports covering it + c), so that a second instance holding
    few particles is not drowned by the first. Candidates are the connected regions above
    ``map_threshold``. With ``score_background_quantile`` q the score is
    ``candidates.detection_score ** (1 - a) * likelihood.relative_score ** a`` (a:
    ``score_relative_weight``), the relative score taken against the q-th quantile of each
    feature's distances over the first round's uniform particles, the frame's background for
    the object, so that one threshold serves lit and dark frames (None: the absolute score
    alone). A candidate is dropped below ``min_score`` (raised per object by ``calibration``),
    when another object's model (``detect(..., rivals=)``) fits its box better by more than
    ``rival_margin``, or a window of the object's room bank (``detect(..., room=)``,
    ``detector.room``) by more than ``room_margin``; both margins are in the weight-normalised
    eq. 3 exponent (mean ``lambda_f D_f^2`` over the features, weighted by eq. 5), each model
    with its own window at the box centre, and 0 drops a box whenever another fits it better.
    Evidence: ``docs/results/detector_config.md``.
    """

    map_first_iteration: int = 1
    """First round whose particles contribute to the eq. 6 map (index)."""
    map_support: float = 0.5
    """Side of the central part of its window a particle adds to (fraction, in (0, 1])."""
    map_density_prior: float | None = 4.0
    """c of the density-normalised map (particles; None: the eq. 6 sum as written)."""
    map_stride_px: int = 2
    """Step of the grid the map is computed on (pixels; 1: every pixel)."""
    map_threshold: float = 0.35
    """Candidate threshold on the map (fraction of its peak, in (0, 1))."""
    score_background_quantile: float | None = 0.05
    """q of the relative score's background distances (in [0, 1]; None: absolute score)."""
    score_relative_weight: float = 0.75
    """Exponent a of the relative score in the detection score (in [0, 1])."""
    box_shapes: bool = True
    """Boxes also try the window turned 90 degrees and a square of its area (lying objects)."""
    min_score: float = 0.5
    """Smallest detection score kept (score, in [0, 1])."""
    rival_margin: float | None = 0.0
    """Drop a box another object's model fits better by more than this (exponent; None: off)."""
    room_margin: float | None = 0.0
    """Drop a box a room-bank window fits better by more than this (exponent; None: off)."""
    nms_iou: float = 0.3
    """Boxes of one object overlapping more than this are merged, the best kept (IoU)."""
    cross_object_iou: float = 0.5
    """``detect_many``: boxes of different objects above this keep the best one (IoU; 1: off)."""
    max_detections: int = 4
    """Most detections returned per object and frame (count)."""

    def __post_init__(self) -> None:
        if not 0 < self.map_threshold < 1:
            raise InputError(f"candidates.map_threshold must be in (0, 1), got "
                             f"{self.map_threshold}")
        if self.map_stride_px < 1:
            raise InputError(f"candidates.map_stride_px must be >= 1, got {self.map_stride_px}")
        if not 0 < self.map_support <= 1:
            raise InputError(f"candidates.map_support must be in (0, 1], got {self.map_support}")
        if self.map_first_iteration < 0:
            raise InputError(f"candidates.map_first_iteration must be >= 0, got "
                             f"{self.map_first_iteration}")
        q = self.score_background_quantile
        if q is not None and not 0 <= q <= 1:
            raise InputError(f"candidates.score_background_quantile must be None or in [0, 1], "
                             f"got {q}")
        if not 0 <= self.score_relative_weight <= 1:
            raise InputError(f"candidates.score_relative_weight must be in [0, 1], got "
                             f"{self.score_relative_weight}")
        if self.rival_margin is not None and not self.rival_margin >= 0:
            raise InputError(f"candidates.rival_margin must be None or >= 0, got "
                             f"{self.rival_margin}")
        if self.room_margin is not None and not self.room_margin >= 0:
            raise InputError(f"candidates.room_margin must be None or >= 0, got "
                             f"{self.room_margin}")
        if self.max_detections < 1:
            raise InputError(f"candidates.max_detections must be >= 1, got "
                             f"{self.max_detections}")


@dataclass(frozen=True)
class CalibrationConfig:
    """What a calibration learnt (``detector.calibration``): ``pfmf learn`` stores it in the
    database, ``pfmf table1`` and ``pfmf detect`` apply it (``calibration.calibrated``)."""

    object_min_scores: tuple[tuple[str, float], ...] = ()
    """(object, smallest score) pairs raising ``candidates.min_score`` (empty: the paper's)."""

    def __post_init__(self) -> None:
        names = [n for n, _ in self.object_min_scores]
        if len(set(names)) != len(names) or not all(
                isinstance(n, str) and 0 <= t <= 1 for n, t in self.object_min_scores):
            raise InputError("calibration.object_min_scores must be distinct (object name, "
                             f"score in [0, 1]) pairs, got {self.object_min_scores}")


VERIFIER_CUES: tuple[str, ...] = ("grey", "colour", "shape", "light")
"""The extended method's verifier cues (``detector.verifier.CUES``)."""


@dataclass(frozen=True)
class VerifierConfig:
    """The ``extended`` method's verifier (``detector.extended``, ``detector.verifier``): a
    classifier of cues beyond the three histograms gives each candidate of the paper's
    filter the probability p that its box shows the queried object; it vetoes the paper's
    detections it doubts and adds the candidates it is sure of. Off for the paper's
    methods."""

    enabled: bool = False
    """Decide with the verifier (False: the paper's decision alone)."""
    name: str = "extended"
    """Which verifier of the database (``verifier/<name>/``): the full one, or an
    ablation's (trained without a cue, or in normal light only)."""
    calibration_of: str = "proposed"
    """The method whose calibrated thresholds and room banks the filter's own decision
    uses (the extended filter is that method's)."""
    veto: float = 0.05
    """A candidate the paper's decision keeps is dropped when p is below this (in [0, 1])."""
    rescue: float = 0.9
    """A candidate the paper's decision drops is kept when p is at least this (in [0, 1])."""
    filter_weight: float = 0.5
    """Exponent a of the filter's own score s in the detection score ``p^(1-a) s^a`` (in
    [0, 1]; 0: p alone)."""
    proposals: bool = True
    """Also verify the frame's depth proposals (``detector.proposals``): boxes where an
    object-sized thing stands out of the depth, whatever the filter found."""
    proposal_min_p: float = 0.7
    """A depth proposal is a detection when the verifier names the object as its most
    likely class with at least this probability (in [0, 1])."""

    def __post_init__(self) -> None:
        if not all(0 <= v <= 1 for v in (self.veto, self.rescue, self.filter_weight,
                                          self.proposal_min_p)):
            raise InputError(f"verifier.veto ({self.veto}), rescue ({self.rescue}), "
                             f"filter_weight ({self.filter_weight}) and proposal_min_p "
                             f"({self.proposal_min_p}) must be in [0, 1]")
        if not self.name or "/" in self.name:
            raise InputError(f"verifier.name must be a plain name, got {self.name!r}")


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker (section 4.5, ``detector.track``); re-detection after a loss uses the
    detector's sections, and every step uses ``likelihood``, ``windows`` and ``frame``.

    Our additions to the paper's tracker: a constant-velocity prior (``motion_gain``,
    ``velocity_smoothing``); the window sized from the initial box (``box_from_init``); a
    running appearance, the histograms of its own estimated boxes in this sequence, compared
    with every particle in a second eq. 3 term whose eq. 5 weights are taken over those
    distances (``online_rate``; the reported weights stay the database's); a grey template
    (``template_weight``, ``detector.template``): each particle's exponent gains
    ``-weight * (1 - c)``, c the normalised correlation coefficient of the target's grey
    template centred there, which places the box to the pixel whatever the light's level,
    and which stays the first frame's (``template_rate`` 0) because a following template
    learns the box's own error; depth centring (``depth_centring``, with
    ``windows.depth_window``): the box centre moved towards the centroid of its window's
    pixels within half the object's depth extent of the depth at the centre, a cue the light
    does not touch. ``white_balance`` "initial" balances the first frame on its own and every
    later one to that frame's balanced white points (von Kries adaptation to a known frame),
    because a scene need not hold anything white; "frame" balances each on its own. Part
    matching is off (``parts``): half-window matches let the particles slide to a quarter of
    the target. Features are computed only in the particles' bounding box grown by half a
    window and ``roi_margin`` window sizes more, which holds windows that depth makes larger
    and keeps the borders of the smoothing and census out of every window. Evidence:
    ``docs/results/tracker.md``."""

    n_particles: int = 100
    """Particles of the tracker (count)."""
    diffusion_px: float = 10.0
    """Std of the per-frame diffusion (pixels)."""
    parts: bool = False
    """Also match part references, with ``windows.use_parts`` (False: whole window only)."""
    white_balance: str = "initial"
    """How frames are balanced, one of ``TRACKER_WHITE_BALANCE`` (name)."""
    colour_smooth_px: float = 0.0
    """The tracker's ``frame.colour_smooth_px`` (pixels; 0: none)."""
    sharpness: float = 4.0
    """Exponent on the eq. 3 likelihood for the estimate and resampling (> 0)."""
    motion_gain: float = 1.0
    """Smoothed box motion applied at prediction (fraction, [0, 1]; 0: random walk)."""
    velocity_smoothing: float = 0.3
    """Weight of the previous velocity in the smoothed box motion (in [0, 1); 0: last move)."""
    still_share: float = 0.0
    """Share of the particles predicted without the box motion, each drawn at random per
    frame (in [0, 1]; 0: every particle gets it): a second motion model for a target that
    stops or turns back, which the constant-velocity prior overshoots."""
    online_rate: float = 0.5
    """Rate the running appearance follows each frame (in [0, 1]; 0: off, the paper's)."""
    box_from_init: bool = True
    """Window of the initial box's shape and physical size (False: the model's ``size_m``)."""
    depth_centring: float = 0.3
    """Way the box centre moves towards its depth centroid (fraction, [0, 1]; 0: off)."""
    template_weight: float = 2.0
    """Weight of the grey-template term in each particle's exponent (>= 0; 0: off)."""
    template_rate: float = 0.0
    """Rate the grey template follows the box in frames not missed (in [0, 1]; 0: fixed)."""
    shape_search: bool = False
    """Also score the estimate's window turned a quarter (width and height swapped) and
    keep the turned shape when it scores ``shape_margin`` better: a target that falls
    over or stands up (False: the shape stays the initial box's)."""
    shape_margin: float = 0.05
    """Score gain the turned window needs over the current one (score units, >= 0)."""
    roi_margin: float = 0.25
    """Features region's margin around the particles, past half a window (window sizes)."""
    lost_score: float = 0.15
    """A frame whose best particle scores below this counts as a miss (score, in [0, 1])."""
    lost_after: int = 3
    """Consecutive misses after which the target is declared lost (frames)."""

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise InputError(f"tracker.n_particles must be at least 1, got {self.n_particles}")
        if self.white_balance not in TRACKER_WHITE_BALANCE:
            raise UnknownNameError("tracker white balance", self.white_balance,
                                   TRACKER_WHITE_BALANCE)
        if self.diffusion_px < 0:
            raise InputError(f"tracker.diffusion_px must be >= 0 pixels, got "
                             f"{self.diffusion_px}")
        if self.sharpness <= 0 or not 0 <= self.velocity_smoothing < 1:
            raise InputError(f"tracker.sharpness must be > 0 ({self.sharpness}) and "
                             f"velocity_smoothing in [0, 1) ({self.velocity_smoothing})")
        if not self.colour_smooth_px >= 0:
            raise InputError(f"tracker.colour_smooth_px must be >= 0 pixels, got "
                             f"{self.colour_smooth_px}")
        if not 0 <= self.depth_centring <= 1:
            raise InputError(f"tracker.depth_centring must be in [0, 1], got "
                             f"{self.depth_centring}")
        if not (self.template_weight >= 0 and 0 <= self.template_rate <= 1):
            raise InputError(f"tracker.template_weight must be >= 0 ({self.template_weight}) "
                             f"and template_rate in [0, 1] ({self.template_rate})")
        if not 0 <= self.online_rate <= 1:
            raise InputError(f"tracker.online_rate must be in [0, 1], got {self.online_rate}")
        if not self.shape_margin >= 0:
            raise InputError(f"tracker.shape_margin must be >= 0, got {self.shape_margin}")
        if not 0 <= self.still_share <= 1:
            raise InputError(f"tracker.still_share must be in [0, 1], got {self.still_share}")
        if self.lost_after < 1:
            raise InputError(f"tracker.lost_after must be >= 1, got {self.lost_after}")


@dataclass(frozen=True)
class DetectorConfig:
    """All parameters of detection and tracking, by section (defaults: the ``proposed``
    method)."""

    particles: ParticleConfig = field(default_factory=ParticleConfig)
    """The detection filter's particles."""
    frame: FrameConfig = field(default_factory=FrameConfig)
    """The colour frame's preparation."""
    likelihood: LikelihoodConfig = field(default_factory=LikelihoodConfig)
    """Features, eq. 3 and eq. 5."""
    windows: WindowConfig = field(default_factory=WindowConfig)
    """The window at a particle."""
    candidates: CandidateConfig = field(default_factory=CandidateConfig)
    """Map, boxes, score and the checks that drop a box."""
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    """Per-object thresholds learnt by a calibration."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    """The tracker."""
    verifier: VerifierConfig = field(default_factory=VerifierConfig)
    """The extended method's verifier (off for the paper's methods)."""

    def __post_init__(self) -> None:
        for f in fields(self):  # each section's type is its default factory
            if not isinstance(getattr(self, f.name), f.default_factory):
                raise InputError(f"DetectorConfig.{f.name} must be a "
                                 f"{f.default_factory.__name__}, got "
                                 f"{type(getattr(self, f.name)).__name__}")
        if not self.candidates.map_first_iteration < self.particles.n_iterations:
            raise InputError(f"candidates.map_first_iteration must be in [0, "
                             f"particles.n_iterations={self.particles.n_iterations}), got "
                             f"{self.candidates.map_first_iteration}")

    def min_score_for(self, name: str) -> float:
        """Smallest detection score kept for object ``name``: ``candidates.min_score``, raised
        by its entry in ``calibration.object_min_scores``."""
        return max([self.candidates.min_score,
                    *(t for n, t in self.calibration.object_min_scores if n == name)])


def override_names() -> tuple[str, ...]:
    """Every ``section.field`` name ``with_overrides`` accepts, in declaration order."""
    return tuple(f"{s.name}.{f.name}" for s in fields(DetectorConfig)
                 for f in fields(s.default_factory))


def with_overrides(config: DetectorConfig, changes: Mapping[str, object]) -> DetectorConfig:
    """``config`` with fields changed by dotted name, e.g. ``{"tracker.roi_margin": 1.0}``
    (validated). A name that is not ``section.field`` raises ``UnknownNameError`` listing the
    valid ones (``override_names``)."""
    valid = override_names()
    by_section: dict[str, dict[str, object]] = {}
    for name, value in changes.items():
        if name not in valid:
            raise UnknownNameError("configuration field", name, valid)
        section, attribute = name.split(".")
        by_section.setdefault(section, {})[attribute] = value
    return replace(config, **{s: replace(getattr(config, s), **kw)
                              for s, kw in by_section.items()})


def _presets() -> dict[str, DetectorConfig]:
    base = DetectorConfig()
    ablations = {
        "colour_only": {"likelihood.features": ("colour",)},
        "texture_only": {"likelihood.features": ("texture",)},
        "depth_only": {"likelihood.features": ("depth",)},
        "fixed_weights": {"likelihood.adaptive_weights": False},
        "no_parts": {"windows.use_parts": False},
        "fixed_scale": {"windows.depth_window": False},
        "no_white_balance": {"frame.white_balance": False},
        "no_colour_smoothing": {"frame.colour_smooth_px": 0.0},
    }
    extended = with_overrides(base, {"verifier.enabled": True, "tracker.diffusion_px": 20.0,
                                     "tracker.still_share": 0.5, "tracker.shape_search": True})
    extended_ablations = {f"extended_no_{c}": c for c in VERIFIER_CUES}
    return {"proposed": base,
            **{name: with_overrides(base, changes) for name, changes in ablations.items()},
            "extended": extended,
            **{name: with_overrides(extended, {"verifier.name": name})
               for name in (*extended_ablations, "extended_normal_light")},
            "extended_no_proposals": with_overrides(extended, {"verifier.proposals": False})}


#: method name -> configuration (a fresh dict of frozen values; never mutated)
PRESETS: dict[str, DetectorConfig] = _presets()
#: command-line spellings of the methods
METHOD_ALIASES: dict[str, str] = {"colour": "colour_only", "color": "colour_only",
                                  "color_only": "colour_only"}


def preset(name: str) -> DetectorConfig:
    """The configuration of a named method (``proposed``, ``colour_only``, ablations)."""
    key = METHOD_ALIASES.get(name, name)
    if key not in PRESETS:
        raise UnknownNameError("method", name, list(PRESETS) + ["colour"])
    return PRESETS[key]
