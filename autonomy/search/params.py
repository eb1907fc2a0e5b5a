"""The nested search's parameters (the mission file's ``[search]`` table), validated."""

from __future__ import annotations

from dataclasses import dataclass, fields

MAXIMA_CHECKS = ("on_completion", "during_survey")


class ParamError(ValueError):
    """A parameter is out of range; ``key`` names it."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


def reaches_final(spacing_m: float, final_spacing_m: float) -> bool:
    """Bins of ``spacing_m`` m are final: at or below ``final_spacing_m`` (to rounding: 150 / 9 is
    not exactly representable)."""
    return spacing_m <= final_spacing_m * (1 + 1e-9)


@dataclass(frozen=True)
class SearchParams:
    """Spacings in metres, depths in metres (down), speed m/s, ``plume_t`` in field units.

    ``maxima_check``: "on_completion" looks for local maxima when a dynamic lawnmower completes
    (the paper's text); "during_survey" also after every track line (its pseudocode), pushing
    the nested survey on top of the interrupted lawnmower.
    ``bin_depth_tolerance``: a reading is survey data only within this many metres of the
    survey depth (so ascents, descents and surfacings never enter the bins); default: the
    profile bin size.
    """

    spiral_spacing: float = 200.0
    spacing0: float = 150.0
    final_spacing: float = 25.0
    plume_t: float = 10.0
    min_sections: int = 2
    sections_limit: int = 2
    profile_bin: float = 10.0
    profile_min_depth: float = 1.0
    profile_max_depth: float = 6.0
    speed: float = 1.3
    spiral_max_radius: float = 0.0  # 0: to the far corner of the region
    grid_origin: tuple[float, float] = (0.0, 0.0)
    maxima_check: str = "on_completion"
    maxima_priority: str = "max"      # order of the maxima to refine: by their bin's "max" or "mean"
    require_closed_contour: bool = False
    bin_depth_tolerance: float = 0.0  # 0: the profile bin size
    survey_depth: float = -1.0  # >= 0 fixes the survey depth (the paper's runs after day 2)
    # the search's variants (closed contours, depth-adaptive, time-aware, several sources) are
    # trees, not keys: see trees/nested_*.xml

    def __post_init__(self) -> None:
        for name in ("spiral_spacing", "spacing0", "final_spacing", "profile_bin", "speed"):
            v = getattr(self, name)
            if not v > 0:
                raise ParamError(name, f"must be a positive number of metres (m/s for speed), got {v!r}")
        if self.final_spacing >= self.spacing0:
            raise ParamError("final_spacing", f"must be smaller than spacing0 ({self.spacing0:g} m), "
                                              f"got {self.final_spacing:g} m")
        if self.min_sections < 1:
            raise ParamError("min_sections", f"must be at least 1, got {self.min_sections!r}")
        if self.sections_limit < 1:
            raise ParamError("sections_limit", f"must be at least 1, got {self.sections_limit!r}")
        if not 0 <= self.profile_min_depth < self.profile_max_depth:
            raise ParamError("profile_max_depth", "profile depths need 0 <= profile_min_depth < profile_max_depth, "
                                                  f"got {self.profile_min_depth!r} and {self.profile_max_depth!r}")
        if self.maxima_priority not in ("max", "mean"):
            raise ParamError("maxima_priority", f"must be \"max\" or \"mean\", got {self.maxima_priority!r}")
        if self.maxima_check not in MAXIMA_CHECKS:
            raise ParamError("maxima_check", f"must be one of {', '.join(MAXIMA_CHECKS)}, got {self.maxima_check!r}")
        if self.bin_depth_tolerance < 0:
            raise ParamError("bin_depth_tolerance", "must be >= 0")
        if self.spiral_max_radius < 0:
            raise ParamError("spiral_max_radius", f"must be >= 0 m (0: out to the region's far corner), "
                                                  f"got {self.spiral_max_radius!r}")
        if not all(abs(c) <= 1e8 for c in self.grid_origin):  # NaN fails too
            raise ParamError("grid_origin", f"must be [x, y] within 1e8 m of the local origin (a bin corner), "
                                            f"got {list(self.grid_origin)!r}")
        if self.survey_depth < 0 and self.survey_depth != -1:
            raise ParamError("survey_depth", f"must be >= 0 m (depth is positive down), or -1 to take it from the "
                                             f"profile, got {self.survey_depth!r}")

    @property
    def depth_tolerance(self) -> float:
        """Metres either side of the survey depth within which readings are survey data."""
        return self.bin_depth_tolerance or self.profile_bin

    def is_final_spacing(self, spacing: float) -> bool:
        """A survey at ``spacing`` m is a final survey: at or below final_spacing (:func:`reaches_final`)."""
        return reaches_final(spacing, self.final_spacing)

    def levels(self) -> list[float]:
        """The survey spacings from spacing0 down to the first at or below final_spacing."""
        out = [self.spacing0]
        while not self.is_final_spacing(out[-1]):
            out.append(out[-1] / 3)
        return out

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in fields(cls)]
