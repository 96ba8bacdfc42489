"""The stage's options: one documented dataclass, defaults in one place, saved resolved into the report."""

from dataclasses import asdict, dataclass, field

MATCHERS = ("auto", "exhaustive", "spatial", "sequential")
MAPPERS = ("auto", "incremental", "global")
SCREEN_MODES = ("auto", "off", "strict")
CAMERA_MODELS = ("SIMPLE_RADIAL", "SIMPLE_PINHOLE", "PINHOLE", "RADIAL", "OPENCV")


@dataclass
class ReconOptions:
    # Longest image side after downscaling, in pixels (the copies in SITE_DIR/images). 0 keeps the originals' size.
    max_image_size: int = 1600
    # JPEG quality of the downscaled copies.
    jpeg_quality: int = 95
    # COLMAP camera model for every camera (one per distinct EXIF make/model/image size).
    camera_model: str = "SIMPLE_RADIAL"
    # Image screening before SfM (screening.py): auto drops only clear blur/exposure outliers of the set, strict
    # more, off none (the scores are reported either way).
    screen: str = "auto"
    # SIFT features per image (not a hard cap: COLMAP duplicates keypoints with two orientations).
    max_num_features: int = 8192
    # auto | exhaustive | spatial | sequential. `auto` picks from the image count, GPS and ordering (see matching.py).
    matcher: str = "auto"
    # auto | incremental | global. `auto` runs incremental and falls back to global when it registers too few.
    mapper: str = "auto"
    # `auto` tries the global mapper when incremental registers fewer than this fraction of the images.
    min_registered_fraction: float = 1.0
    # A registered image must observe at least this many triangulated points (COLMAP's absolute-pose minimum is 30
    # inliers) and sit no farther from the median camera centre than `max_centre_spread` times the median distance;
    # others are dropped from the model and listed in `unregistered_images` with the reason (support.py).
    min_supported_points: int = 30
    max_centre_spread: float = 10.0
    # Up to this many images `auto` matches exhaustively (all pairs); beyond it, spatial or sequential.
    exhaustive_max_images: int = 60
    # Images each image is matched with in sequential matching.
    sequential_overlap: int = 10
    # Spatial matching: neighbours per image and their maximum distance (metres, horizontal).
    spatial_max_neighbors: int = 30
    spatial_max_distance_m: float = 150.0
    # Use GPS (when most images carry it) to produce a metric ENU frame.
    use_gps: bool = True
    # Assumed GPS standard deviation (metres) horizontally / vertically, for the pose-prior covariance.
    gps_sigma_xy_m: float = 2.0
    gps_sigma_z_m: float = 3.0
    # The smallest inlier radius (metres) of the camera-centre to GPS similarity: the radius itself comes from the
    # GPS noise estimated on the data (its 99 % radius), never below this; positions beyond it are reported.
    gps_ransac_max_error_m: float = 3.0
    # The GPS altitudes count as drifting (horizontal-only georeference) when, after a horizontal fit, the altitude
    # minus the camera height trends with capture time by more than 3 x the altitude noise around the trend (and 3 x
    # gps_ransac_max_error_m) with at least this R^2.
    altitude_drift_min_r2: float = 0.5
    # Fraction of images with GPS above which the frame is metric ENU.
    gps_min_fraction: float = 0.5
    # Seed for COLMAP's RANSAC and mapper (determinism).
    seed: int = 0
    # Threads for COLMAP (-1: all cores).
    num_threads: int = -1
    extra: dict = field(default_factory=dict)

    def validate(self) -> None:
        from .errors import ReconError

        def bad(name, value, allowed):
            raise ReconError("bad_option", f"option {name} = {value!r} is not allowed", f"use {allowed}")

        if self.matcher not in MATCHERS:
            bad("matcher", self.matcher, " | ".join(MATCHERS))
        if self.mapper not in MAPPERS:
            bad("mapper", self.mapper, " | ".join(MAPPERS))
        if self.screen not in SCREEN_MODES:
            bad("screen", self.screen, " | ".join(SCREEN_MODES))
        if self.camera_model not in CAMERA_MODELS:
            bad("camera_model", self.camera_model, " | ".join(CAMERA_MODELS))
        if self.max_image_size != 0 and self.max_image_size < 64:
            bad("max_image_size", self.max_image_size, "0 (keep size) or >= 64 pixels")
        if not 0.0 < self.min_registered_fraction <= 1.0:
            bad("min_registered_fraction", self.min_registered_fraction, "a fraction in (0, 1]")
        if not 1 <= self.jpeg_quality <= 100:
            bad("jpeg_quality", self.jpeg_quality, "1..100")
        if self.min_supported_points < 0:
            bad("min_supported_points", self.min_supported_points, "0 (no check) or a positive count, e.g. 30")
        if not self.max_centre_spread > 1.0:
            bad("max_centre_spread", self.max_centre_spread, "a factor above 1, e.g. 10")
        if self.max_num_features < 100:
            bad("max_num_features", self.max_num_features, ">= 100")

    def to_dict(self) -> dict:
        return asdict(self)
