"""The detector's and tracker's configuration: every parameter named, with its unit.

``PRESETS`` holds the methods compared in the experiments. ``colour_only`` (the paper's
"previous method") is the *same code* as ``proposed`` with only the colour feature enabled;
the ablations switch one thing off each.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from pfmf.errors import InputError, UnknownNameError

#: the three features, in the order used everywhere (eq. 3: c, t, s)
FEATURES: tuple[str, ...] = ("colour", "texture", "depth")
RESAMPLERS: tuple[str, ...] = ("systematic", "residual")
PART_MATCHING: tuple[str, ...] = ("best", "layout")
TRACKER_WHITE_BALANCE: tuple[str, ...] = ("initial", "frame")


@dataclass(frozen=True)
class DetectorConfig:
    """All parameters of detection and tracking (defaults are the ``proposed`` method)."""

    # --- particles (detection) -----------------------------------------------------------
    n_particles: int = 200
    """Particles per detection query (count)."""
    n_iterations: int = 5
    """Rounds of weighting, resampling and diffusion per detection query (count)."""
    resampling: str = "systematic"
    """Resampling scheme: ``systematic`` or ``residual``."""
    diffusion_px: float = 24.0
    """Std of the Gaussian diffusion after the first round (pixels)."""
    diffusion_final_px: float = 4.0
    """Std of the diffusion after the last round; geometric in between (pixels)."""
    uniform_fraction: float = 0.15
    """Fraction of particles re-drawn uniformly over the image after each resampling, so that
    a second instance or object is still found (fraction in [0, 1))."""
    local_fraction: float = 0.5
    """Fraction of the resampled particles drawn inside their own image cell rather than
    over the whole image, so that every mode keeps particles (fraction in [0, 1])."""
    mode_cell_px: int = 80
    """Side of the square image cells of the local resampling (pixels)."""
    # --- the frame (before any feature) -------------------------------------------------
    white_balance: bool = True
    """White-patch colour constancy (``detector.white_balance``) before the features are
    computed: the frame stretched so that its brightest white point reaches 255 and, when
    its channels' white points differ enough to show a colour cast, each channel stretched
    to its own; False: the frame as it comes (the paper). Not in the paper: colour
    identification at the true boxes of the cast tuning scenes 0.06 -> 0.50, normal light
    unchanged (0.88); held-out Table 1 F, different colour 0.108 -> 0.321, dark 0.302 ->
    0.436 (with ``colour_smooth_px``), normal 0.506 -> 0.503."""
    white_point_percentile: float = 99.9
    """Percentile of a channel's values taken as its white point (percent, in (0, 100])."""
    white_balance_max_gain: float = 64.0
    """Largest gain white balance applies to a channel (factor, >= 1)."""
    white_balance_ratio_from: float = 2.0
    """White points differing by less than this factor get no chromatic correction, only the
    common stretch: the normal lamps' own tint, under which the references were learnt
    (largest ratio measured in normal light: 1.64 in the living-room scenes, 1.9 on the
    sweep stage; factor >= 1)."""
    white_balance_ratio_full: float = 2.5
    """White points differing by this factor or more are equalised fully; in between the
    correction grows with the log of the ratio (factor; smallest ratio of a cast scene
    measured: 2.63)."""
    colour_smooth_px: float = 1.0
    """Std of a Gaussian smoothing of the (white-balanced) colour frame before its HS
    histogram (pixels; 0: none, the paper; the texture's grey image has its own smoothing).
    A dark frame's sensor noise scatters hue; smoothed after the stretch, the hue keeps its
    resolution: colour identification at the true boxes of the dark tuning scenes 0.46 ->
    0.70 at 1 px (normal 0.88 -> 0.89); held-out Table 1 F, dark 0.284 -> 0.436, normal
    0.477 -> 0.503, different colour 0.318 -> 0.321 (1.5 px on the tuning scenes: 0.511 /
    0.308 / 0.341 against 1 px's 0.521 / 0.289 / 0.358)."""
    # --- likelihood (eq. 3 and 5) --------------------------------------------------------
    features: tuple[str, ...] = FEATURES
    """Features enabled, a subset of ``colour``, ``texture``, ``depth``."""
    lambda_colour: float = 8.0
    """lambda_c of eq. 3: scale of the squared colour distance (dimensionless)."""
    lambda_texture: float = 8.0
    """lambda_t of eq. 3: scale of the squared texture distance (dimensionless)."""
    lambda_depth: float = 8.0
    """lambda_s of eq. 3: scale of the squared depth distance (dimensionless)."""
    adaptive_weights: bool = True
    """Eq. 5 feature weights recomputed every round / frame; False: every weight fixed to 1."""
    scene_weights: bool = True
    """In ``detect_many``, eq. 5 over the particles of every object queried in the frame
    (False: over each object's own particles, as ``detect`` always does)."""
    use_parts: bool = True
    """Also match a half-size window at the particle against the model's part references;
    False: whole window against part 0 only."""
    part_matching: str = "best"
    """How parts are matched (with ``use_parts``): ``best``, a half-size window at the particle
    against every part reference, the smallest distance of whole and parts kept (a part
    alone can match); ``layout``, each grid part of the particle's window against the same
    part of the same view, the root mean square of the whole's and the parts' distances
    kept per view (the parts' arrangement must match too)."""
    # --- window size (section 4.2) -------------------------------------------------------
    depth_window: bool = True
    """Window size from the depth at the particle (f * size_m / z); False: search every
    reference scale at each particle and keep the best (the fixed-scale baseline)."""
    depth_search_radius_px: int = 6
    """Half-size of the neighbourhood searched for a valid depth when the particle's own
    pixel has none (pixels)."""
    min_window_px: int = 12
    """Smallest window side (pixels)."""
    max_window_px: int = 320
    """Largest window side (pixels)."""
    # --- probability map and candidates (section 4.4) ------------------------------------
    map_first_iteration: int = 1
    """Rounds from this index on contribute their particles to the eq. 6 map (index)."""
    map_support: float = 0.5
    """Each particle adds to the map over the central part of its window of this relative
    side (fraction of the window's width and height, in (0, 1])."""
    map_density_prior: float | None = 4.0
    """None: the eq. 6 sum as written. A number c: the sum at each pixel divided by (the
    number of particle supports covering it + c), so that a second instance holding few
    particles is not drowned by the first (particles)."""
    map_stride_px: int = 2
    """The map is computed on a grid of this many pixels (1: every pixel) (pixels)."""
    map_threshold: float = 0.35
    """Candidate threshold on the eq. 6 map, normalised to [0, 1] (fraction of its peak)."""
    score_background_quantile: float | None = 0.05
    """A number q: the detection score is ``detect.detection_score ** (1 - a) *
    likelihood.relative_score ** a`` (a: ``score_relative_weight``), the relative score
    against the q-th quantile of each feature's distances over the first round's (uniform)
    particles, the frame's background for the object. None: ``candidates.detection_score``
    alone (absolute)."""
    score_relative_weight: float = 0.75
    """Exponent a of the relative score in the detection score (in [0, 1]). Measured on the
    seed-101 tune set (7 scenes per condition, best single threshold per cell): the
    relative score's best thresholds lie at 0.51-0.65 in every condition and method, the
    absolute score's at 0.02-0.43 (no one threshold serves lit and dark frames); a = 0.75
    with ``min_score`` 0.5 gave normal-light F 0.51 (proposed) / 0.44 (colour only)."""
    box_shapes: bool = True
    """Candidate boxes also try the model window turned by 90 degrees and a square of the
    same area (lying or turned objects); the best whole-window fit wins. False: the model
    window's shape only."""
    min_score: float = 0.5
    """Smallest detection score kept (in [0, 1]; see ``score_background_quantile``)."""
    object_min_scores: tuple[tuple[str, float], ...] = ()
    """(object name, smallest score) pairs that raise ``min_score`` for those objects: the
    thresholds a calibration learnt (``detector.calibration``; ``pfmf learn`` stores them in
    the database, ``pfmf table1`` and ``pfmf detect`` apply them). Empty: ``min_score`` for
    every object (the paper's single threshold)."""
    rival_margin: float | None = 0.0
    """With rival models given (``detect(..., rivals=)``: the other objects of the
    database), a detection is dropped when another object's model fits its box better by
    more than this, in the weight-normalised eq. 3 exponent (mean ``lambda_f D_f^2`` over
    the features, weighted by eq. 5), each model with its own window at the box centre.
    None: no check. Measured on 180 tuning scenes (seed 303, two halves of 30 per
    condition), before the white balance: margin 0.2 took normal-light F 0.507 -> 0.542 and
    0.491 -> 0.556, different colour and dark within +-0.005, and margin 0 halved F under
    the cast. With the frame preparation and the calibration (the same scenes, thresholds
    learnt on one half and scored on the other, mean of both; normal / different colour /
    dark): 0.2 0.620 / 0.275 / 0.418, 0.1 0.632 / 0.275 / 0.441, 0 0.656 / 0.273 / 0.433.
    Held-out Table 1 (seed 2026), 0.2 -> 0: 0.560 / 0.303 / 0.465 -> 0.590 / 0.308 /
    0.502. 0: a detection is dropped whenever another object fits its box better."""
    room_margin: float | None = 0.0
    """With a room bank given (``detect(..., room=)``: the object's windows on the room in
    the calibration frames, ``detector.room``), a detection is dropped when the bank window
    that fits its box best fits it better than the object's own model by more than this
    (the ``rival_margin`` exponent). None: no check. Margin 0 was fixed on the tuning
    scenes (seed 303). The held-out reference run (seed 2026), with the thresholds learnt
    with the check in place: proposed F 0.590 / 0.308 / 0.502 -> 0.625 / 0.314 / 0.480,
    colour only 0.507 / 0.153 / 0.365 -> 0.567 / 0.160 / 0.367
    (``docs/reference_run/detection_ceiling.md``, last section)."""
    nms_iou: float = 0.3
    """Boxes of one object overlapping more than this are merged, the best kept (IoU)."""
    cross_object_iou: float = 0.5
    """In ``detect_many``, boxes of different objects overlapping more than this keep only
    the best-scoring one (IoU; 1 disables)."""
    max_detections: int = 4
    """Most detections returned per object and frame (count)."""
    # --- tracking (section 4.5) ----------------------------------------------------------
    tracker_particles: int = 100
    """Particles of the tracker (count)."""
    tracker_diffusion_px: float = 10.0
    """Std of the tracker's per-frame diffusion (pixels)."""
    tracker_parts: bool = False
    """The tracker also matches part references (False: whole window only; half-window
    matches let its particles slide to a quarter of the target)."""
    tracker_white_balance: str = "initial"
    """How the tracker balances its frames (with ``white_balance``): ``initial``, the first
    frame on its own (as detection does) and every later one to that frame's balanced white
    points (von Kries adaptation to a known frame); ``frame``, every frame on its own. A
    scene need not hold anything white: on the warm sweep stage, balancing each cast frame
    on its own recoloured it away from the references."""
    tracker_colour_smooth_px: float = 0.0
    """The tracker's ``colour_smooth_px`` (pixels; re-detection after a loss uses the
    detector's). 0: on the demo sweep (cereal box carried into a held dark end) the
    dark-half AUC is 0.855 unsmoothed against 0.843 at 1 px, and the colour weight at the
    held dark end 0.26 of its normal-light value against 0.46: the running appearance
    already follows the dark target's hue, and the smoothing would keep colour in play."""
    tracker_sharpness: float = 4.0
    """Exponent on the eq. 3 likelihood for the tracker's estimate and resampling (>= 1)."""
    tracker_motion_gain: float = 1.0
    """Fraction of the smoothed box motion applied to the particles at prediction (0: a
    pure random walk; 1: constant velocity) (in [0, 1])."""
    tracker_velocity_smoothing: float = 0.3
    """Weight of the previous velocity in the smoothed box motion (in [0, 1); 0: last move).
    The four tracker defaults above (diffusion 10 px, sharpness 4, gain 1, smoothing 0.3,
    with ``tracker_box_from_init``) were chosen on carry sweeps to dark of 14 objects (seed
    0): mean dark-half success-plot AUC 0.77 -> 0.85 (``cv2.TrackerMIL`` 0.84). Over all 18
    objects (``benchmarks/tracker_sweeps.py``, docs/reference_run/sweeps.md): carry to dark
    0.84 (MIL 0.83); held out (seed 1) pan to dark 0.85 (MIL 0.84), carry to a colour cast
    0.81 (MIL 0.82); the old defaults gave 0.61 on 7 of those pans."""
    tracker_online_rate: float = 0.5
    """Rate at which the tracker's running appearance (the histograms of its own estimated
    boxes in this sequence) follows each new frame (in [0, 1]; 0: off, the paper's tracker,
    which compares with the database alone). When on, a second eq. 3 term compares every
    particle with that appearance, its eq. 5 weights taken over those distances; the
    reported weights stay the database's. Mean dark-half AUC over the 18 objects' sweeps
    with the last sixth held dark (``benchmarks/tracker_sweeps.py``), 0 -> 0.5: carry to
    dark (seed 0, where 0.5 and 1 were tried: 0.80 both) 0.78 -> 0.80; held out (seed 1)
    pan to dark 0.78 -> 0.81, carry to a colour cast 0.79 -> 0.82 (``cv2.TrackerMIL`` 0.82,
    0.82, 0.82)."""
    tracker_box_from_init: bool = True
    """The tracker's window keeps the shape and physical size of the box it starts from
    (its pixel size times the depth at its centre over f), sized from depth frame by frame;
    False: the model's physical size (``size_m``)."""
    tracker_depth_centring: float = 0.3
    """Fraction of the way the tracker's box centre moves towards the centroid of the pixels
    of its window within half the object's depth extent of the depth at the centre (a cue
    the light does not touch: it pulls a lagging box back onto the object; only with
    ``depth_window``); 0: off (fraction in [0, 1]). Mean dark-half AUC of the 18
    carry-to-dark sweeps with the last sixth held dark (seed 0,
    ``benchmarks/tracker_sweeps.py``): 0 -> 0.801, 0.3 -> 0.827, 0.5 -> 0.822, 1 -> 0.789
    (``cv2.TrackerMIL`` 0.824)."""
    tracker_template_weight: float = 2.0
    """Weight of the tracker's grey-template term (our addition, ``detector.template``): each
    particle's exponent gains ``-weight * (1 - c)``, c the normalised correlation coefficient
    of the target's grey template centred there, which places the box to the pixel and does
    not change with the light's level (>= 0; 0: off). Mean dark-half AUC of the 18
    carry-to-dark sweeps with the last sixth held dark (seed 0,
    ``benchmarks/tracker_sweeps.py``, docs/reference_run/sweeps.md): off 0.827; weight 2
    0.886, 4 0.889 (template rate 0, full size); weight 2 at rate 0.1 0.840; as built
    (weight 2, rate 0, reduced scale past ``template.MAX_SIDE_PX``) 0.884 (``cv2.TrackerMIL``
    0.824). Held out (seed 1): pan to dark 0.838 -> 0.891, carry to a colour cast 0.847 ->
    0.887 (MIL 0.820, 0.821)."""
    tracker_template_rate: float = 0.0
    """Rate at which the grey template follows the tracker's box in each frame not scored as a
    miss (in [0, 1]; 0: the template of the first frame's box, or of the box a re-detection
    found, throughout). A following template learns the box's own error: on the tuning
    sweeps the coffee mug's box slid 12 px down its table at rate 0.1 (dark-half AUC 0.663,
    0.892 at rate 0)."""
    tracker_roi_margin: float = 0.25
    """Features are computed only in the particles' bounding box grown by half a window and
    this many window sizes more on each side (multiple of the window size). The margin
    holds windows that depth makes larger than the tracked size, and keeps the borders of
    the smoothing and census out of every window. 1.0 before: mean dark-half AUC of the 18
    sweeps of ``benchmarks/tracker_sweeps.py`` (carry to dark seed 0, pan to dark and carry
    to a cast seed 1) 0.884 / 0.891 / 0.887 at 1.0, 0.887 / 0.890 / 0.886 at 0.25, with the
    same success rates; the step's region has 0.5-0.6 of the pixels and the step took
    0.6-0.7 of the time on the real clip."""
    lost_score: float = 0.15
    """A frame whose best particle scores below this counts as a miss (in [0, 1])."""
    lost_after: int = 3
    """Consecutive misses after which the target is declared lost (frames)."""

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def lambdas(self) -> dict[str, float]:
        """Feature -> lambda of eq. 3."""
        return {"colour": self.lambda_colour, "texture": self.lambda_texture,
                "depth": self.lambda_depth}

    def min_score_for(self, name: str) -> float:
        """Smallest detection score kept for object ``name`` (``min_score``, raised by its
        entry in ``object_min_scores``)."""
        return max([self.min_score, *(t for n, t in self.object_min_scores if n == name)])

    def with_(self, **changes) -> DetectorConfig:
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)


def _validate(c: DetectorConfig) -> None:
    if c.n_particles < 1 or c.tracker_particles < 1:
        raise InputError(
            f"n_particles ({c.n_particles}) and tracker_particles ({c.tracker_particles}) "
            "must be at least 1")
    if c.n_iterations < 1:
        raise InputError(f"n_iterations must be at least 1, got {c.n_iterations}")
    if c.resampling not in RESAMPLERS:
        raise UnknownNameError("resampling scheme", c.resampling, RESAMPLERS)
    if c.part_matching not in PART_MATCHING:
        raise UnknownNameError("part matching", c.part_matching, PART_MATCHING)
    if c.tracker_white_balance not in TRACKER_WHITE_BALANCE:
        raise UnknownNameError("tracker white balance", c.tracker_white_balance,
                               TRACKER_WHITE_BALANCE)
    if not c.features:
        raise InputError(f"at least one feature must be enabled; valid features: "
                         f"{', '.join(FEATURES)}")
    for f in c.features:
        if f not in FEATURES:
            raise UnknownNameError("feature", f, FEATURES)
    if len(set(c.features)) != len(c.features):
        raise InputError(f"features listed twice: {c.features}")
    if min(c.lambda_colour, c.lambda_texture, c.lambda_depth) <= 0:
        raise InputError(f"lambdas must be > 0, got {c.lambdas}")
    if not 0 <= c.uniform_fraction < 1:
        raise InputError(f"uniform_fraction must be in [0, 1), got {c.uniform_fraction}")
    if not 0 <= c.local_fraction <= 1 or c.mode_cell_px < 1:
        raise InputError(f"local_fraction must be in [0, 1] ({c.local_fraction}) and "
                         f"mode_cell_px >= 1 ({c.mode_cell_px})")
    if not 0 < c.map_threshold < 1:
        raise InputError(f"map_threshold must be in (0, 1), got {c.map_threshold}")
    if c.map_stride_px < 1:
        raise InputError(f"map_stride_px must be >= 1, got {c.map_stride_px}")
    if not 0 < c.map_support <= 1:
        raise InputError(f"map_support must be in (0, 1], got {c.map_support}")
    if not 1 <= c.min_window_px <= c.max_window_px:
        raise InputError(f"need 1 <= min_window_px ({c.min_window_px}) <= max_window_px "
                         f"({c.max_window_px})")
    if not 0 <= c.map_first_iteration < c.n_iterations:
        raise InputError(f"map_first_iteration must be in [0, n_iterations={c.n_iterations}), "
                         f"got {c.map_first_iteration}")
    if c.diffusion_px < 0 or c.diffusion_final_px < 0 or c.tracker_diffusion_px < 0:
        raise InputError("diffusion std must be >= 0 pixels")
    if c.tracker_sharpness <= 0 or not 0 <= c.tracker_velocity_smoothing < 1:
        raise InputError(f"tracker_sharpness must be > 0 ({c.tracker_sharpness}) and "
                         f"tracker_velocity_smoothing in [0, 1) ({c.tracker_velocity_smoothing})")
    q = c.score_background_quantile
    if q is not None and not 0 <= q <= 1:
        raise InputError(f"score_background_quantile must be None or in [0, 1], got {q}")
    if not 0 <= c.score_relative_weight <= 1:
        raise InputError(f"score_relative_weight must be in [0, 1], got "
                         f"{c.score_relative_weight}")
    if c.rival_margin is not None and not c.rival_margin >= 0:
        raise InputError(f"rival_margin must be None or >= 0, got {c.rival_margin}")
    if c.room_margin is not None and not c.room_margin >= 0:
        raise InputError(f"room_margin must be None or >= 0, got {c.room_margin}")
    if not (c.colour_smooth_px >= 0 and c.tracker_colour_smooth_px >= 0):
        raise InputError(f"colour_smooth_px ({c.colour_smooth_px}) and "
                         f"tracker_colour_smooth_px ({c.tracker_colour_smooth_px}) must be "
                         ">= 0 pixels")
    if not 1 <= c.white_balance_ratio_from <= c.white_balance_ratio_full:
        raise InputError(f"need 1 <= white_balance_ratio_from ({c.white_balance_ratio_from}) "
                         f"<= white_balance_ratio_full ({c.white_balance_ratio_full})")
    if not 0 < c.white_point_percentile <= 100 or not c.white_balance_max_gain >= 1:
        raise InputError(f"white_point_percentile must be in (0, 100] "
                         f"({c.white_point_percentile}) and white_balance_max_gain >= 1 "
                         f"({c.white_balance_max_gain})")
    if not 0 <= c.tracker_depth_centring <= 1:
        raise InputError(f"tracker_depth_centring must be in [0, 1], got "
                         f"{c.tracker_depth_centring}")
    if not (c.tracker_template_weight >= 0 and 0 <= c.tracker_template_rate <= 1):
        raise InputError(f"tracker_template_weight must be >= 0 ({c.tracker_template_weight}) "
                         f"and tracker_template_rate in [0, 1] ({c.tracker_template_rate})")
    if not 0 <= c.tracker_online_rate <= 1:
        raise InputError(f"tracker_online_rate must be in [0, 1], got {c.tracker_online_rate}")
    names = [n for n, _ in c.object_min_scores]
    if len(set(names)) != len(names) or not all(
            isinstance(n, str) and 0 <= t <= 1 for n, t in c.object_min_scores):
        raise InputError("object_min_scores must be distinct (object name, score in [0, 1]) "
                         f"pairs, got {c.object_min_scores}")
    if c.max_detections < 1 or c.lost_after < 1 or c.depth_search_radius_px < 0:
        raise InputError("max_detections and lost_after must be >= 1, depth_search_radius_px "
                         ">= 0")


def _presets() -> dict[str, DetectorConfig]:
    base = DetectorConfig()
    return {
        "proposed": base,
        "colour_only": base.with_(features=("colour",)),
        "texture_only": base.with_(features=("texture",)),
        "depth_only": base.with_(features=("depth",)),
        "fixed_weights": base.with_(adaptive_weights=False),
        "no_parts": base.with_(use_parts=False),
        "fixed_scale": base.with_(depth_window=False),
        "no_white_balance": base.with_(white_balance=False),
        "no_colour_smoothing": base.with_(colour_smooth_px=0.0),
    }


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
