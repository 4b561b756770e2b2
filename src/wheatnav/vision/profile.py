"""Vision parameter profiles: one frozen dataclass per stage, loaded from TOML and validated.

A profile is a TOML file with the sections ``[colour]``, ``[lines]``, ``[region]`` and
``[geometry]``; every key, its unit and its allowed range are in the declarative table
`SCHEMA` below (and documented in the embedded ``default.toml``). A key that is missing
takes the default; an unknown key, a wrong type or a value out of range raises
`ProfileError` with one line naming the key and the allowed range.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from wheatnav.schema import Spec, check_table


class ProfileError(ValueError):
    """A vision profile is unreadable or has a bad key/value (one line, names the key)."""


@dataclass(frozen=True)
class ColourParams:
    """Cut-plane colour segmentation in the HSV cylinder (paper eqs. 1-4).

    Attributes
    ----------
    hue_min_deg, hue_max_deg : float
        Hue half-planes phi1 and phi2, degrees in [0, 360). The wedge runs
        counter-clockwise from phi1 to phi2 and wraps through 0 when phi1 > phi2.
    plane_a, plane_b : float
        The shade plane ``a * S + V = b`` with S and V in [0, 1].
    plane_side : str
        ``"above"`` keeps ``a*S + V >= b``, ``"below"`` keeps ``a*S + V <= b``.
    score_weight_s, score_weight_v : float
        Crop-versus-soil score inside the wedge is ``ws*S + wv*V`` (S, V in [0, 1]; weights
        in [-2, 2]): ripe wheat is a deeper, more saturated gold than soil, stubble and
        straw of the same hue, which are paler.
    soil_threshold : float
        Default threshold on that score (pixels above it are crop), [-4, 4].
    adaptive : bool
        Re-estimate the threshold per frame (Otsu on the score histogram of the wedge pixels).
    adaptive_range : float
        The per-frame threshold stays within ``soil_threshold +- adaptive_range``.
    min_separability, full_separability : float
        Otsu's between-class over total variance at which the per-frame threshold starts to
        be trusted and is fully trusted, [0, 1] (a single Gaussian mode gives 0.64); in
        between it is blended with ``soil_threshold``.
    threshold_bands : int
        Horizontal image bands with their own per-frame threshold, [1, 8].
    band_drop_max : float
        A nearer band's per-frame threshold stays at least the farther band's minus this
        (score units; negative = off): near crop is no paler than far crop, and a near band
        of bare ground with a shadow on it would otherwise split the ground.
    second_direction, second_direction_deg, second_threshold : bool, float, float
        A second crop-versus-soil score ``cos(a)*S + sin(a)*V`` (a in degrees, [-180, 180];
        default 0 = saturation alone) with its own default threshold, adapted per frame the
        same way; its crop class is added to the first's. Shaded wheat is darker than the
        soil, sunlit wheat brighter: the union covers both, the stalk and stand stages reject
        what else it lets in.
    blur_px : int
        Box blur of the working HSV image before the tests (working pixels, odd; 0 = off).
    median_px : int
        Median filter (working pixels, odd; 0 = off) of the colour mask against noise speckle.
    texture_ratio, texture_min, texture_length_px : float, float, int
        Vertical-texture cue (see `stages.vertical_texture`): candidates whose horizontal
        gradient, averaged over ``texture_length_px`` working rows, exceeds ``texture_ratio``
        times the vertical one plus ``texture_min`` count as crop-coloured even below the
        threshold (0 = off).
    greener_hue_gap_deg, greener_chroma_gap, greener_separability, greener_min_share, greener_bands
        Unripe wheat and weeds beside ripe wheat (see `stages.drop_greener`): per horizontal
        band, the crop-coloured hues are split in two (Otsu; separability at least
        ``greener_separability``, each class at least ``greener_min_share`` of the pixels,
        mean hues ``greener_hue_gap_deg`` apart; 0 = off) and the upper-hue class is dropped
        when its chromaticity ``g/(r+g)`` is also higher by ``greener_chroma_gap``.
    greener_propagate : bool
        A band without a split of its own whose hues above a neighbouring band's cut fill at
        least half of it, and are greener than that band's ripe class, drops them too.
    greener_min_separation, greener_max_mixing, greener_mixing_px : float, float, int
        A band's own split must also be two populations (`stages.greener_split_stats`):
        class means of ``g/(r+g)`` at least ``greener_min_separation`` pooled standard
        deviations apart (0 = off; 2 = two modes), and at most ``greener_max_mixing`` lower-hue
        share around the upper-hue pixels in a ``greener_mixing_px`` working-pixel square
        (1 = off): one population cut by hue is neither.
    green_max_deg : float
        Green plants (`stages.green_plants`): hues beyond ``hue_max_deg`` up to this (degrees;
        0 = off) on the shade plane's kept side are never part of the stand (the final
        closing does not fill them).
    crop_green_margin_deg, crop_green_spread, crop_green_noise, crop_green_rows_px : float, float, float, int
        Green plants among the ripe crop (`stages.green_among_crop`): a pixel of the stand whose
        hue, averaged over ``crop_green_rows_px`` working rows down its column, lies above its
        band's median crop hue by at least ``crop_green_margin_deg`` (degrees; 0 = off) and by
        ``crop_green_spread`` times the crop's lower-side hue spread, with a colour shift of more
        than ``crop_green_noise`` times the frame's estimated noise, is dropped from the stand
        (with ``crop_green_among_px`` > 0 only where ripe crop lies within that many working
        pixels on both sides in its row, so that a weed in front of the stand's foot is kept;
        0 = anywhere, the default).
    crop_green_group_rows : int
        `stages.green_among_crop` decides once per group of this many working rows (1-4), on
        the column mean centred on the group (`stages.green_rows`); 1 is one decision per
        row (the default), 2 one per row pair on a 6-row mean, half the stage's cost (see
        docs/vision.md, Speed round 8: with ``crop_green_sample`` 1.07-1.09x faster observe(),
        quality unchanged, but it lost 3 of the 5 slip rows of session 8's matrix).
    crop_green_sample : bool
        `stages.green_among_crop` takes its statistics (the hue histograms and the noise's
        steps) from every `stages.sample_step`-th group and column only, as the colour stage
        does (the column means average several rows: neighbouring groups share most of them);
        every pixel is still decided. Off by default (opt-in with groups of 2).
    exposure_percentile, exposure_target : float
        Exposure normalisation: V is scaled so that this percentile of V over the frame
        lands on the target, [0, 1] (percentile 0 switches it off), so the thresholds hold
        from morning to afternoon and across cameras' exposure.
    """

    hue_min_deg: float = 18.0
    hue_max_deg: float = 50.0
    plane_a: float = 1.0
    plane_b: float = 0.3
    plane_side: str = "above"
    score_weight_s: float = 1.0
    score_weight_v: float = -1.0
    soil_threshold: float = 0.0
    adaptive: bool = True
    adaptive_range: float = 0.3
    min_separability: float = 0.6
    full_separability: float = 0.75
    threshold_bands: int = 2
    second_direction: bool = True
    second_direction_deg: float = 0.0
    second_threshold: float = 0.45
    texture_ratio: float = 0.0
    median_px: int = 0
    blur_px: int = 3
    texture_min: float = 4.0
    texture_length_px: int = 9
    exposure_percentile: float = 0.0
    exposure_target: float = 1.0
    greener_hue_gap_deg: float = 5.0
    greener_chroma_gap: float = 0.015
    greener_separability: float = 0.66
    greener_min_share: float = 0.03
    greener_bands: int = 3
    greener_propagate: bool = True
    green_max_deg: float = 0.0
    greener_min_separation: float = 2.0
    greener_max_mixing: float = 0.25
    greener_mixing_px: int = 7
    band_drop_max: float = 0.05
    crop_green_margin_deg: float = 10.0
    crop_green_spread: float = 2.5
    crop_green_noise: float = 2.0
    crop_green_rows_px: int = 7
    crop_green_among_px: int = 0
    crop_green_group_rows: int = 1
    crop_green_sample: bool = False


@dataclass(frozen=True)
class LineParams:
    """Vertical line (stalk) detection and the length check.

    Attributes
    ----------
    tilt_deg : float
        Tilt tolerance +-x, degrees from the image vertical.
    min_length_px : float
        Shortest stalk segment kept, pixels of the *input* image.
    min_height_m : float
        Shortest stalk kept in metres: through the camera model the pixel minimum
        grows where the ground is near (0 switches the metric check off).
    max_length_px : float
        Cap on the metric minimum, pixels of the input image (tall near stalks
        leave the frame).
    bands : int
        Number of horizontal image bands, each with its own metric minimum.
    gap_px : int
        Breaks of up to ``2 * gap_px`` working rows along a stalk are bridged (noise).
    texture_ratio, texture_reach_px : float, int
        Stalk pixels must lie within ``texture_reach_px`` working pixels of vertical texture
        in the frame (`stages.vertical_texture` with this gradient ratio; 0 = off): a uniform
        shadow or blob in the colour mask has long vertical runs but no stalks.
    min_contrast, contrast_window_px : float, int
        The shadow test (`wheatnav.vision.shadow.textured_stalks`): stalk pixels need a
        relative horizontal contrast of at least ``min_contrast`` [0, 1] (0 = off) in a
        ``contrast_window_px`` square of working pixels; a cast shadow on bare soil has none.
    shade_soil_cut : bool
        The shadow test applied to the colour mask too, before the vertical lines
        (`stages.shaded_soil_cut`, needs ``min_contrast`` > 0): crop-coloured pixels without
        that texture and less saturated than their band's soil are a cast shadow on soil.
        Off by default (session 9: better masks, but the 12:00 10 % slip row lost on three
        seeds in the closed loop).
    """

    tilt_deg: float = 5.0
    min_length_px: float = 12.0
    min_height_m: float = 0.45
    max_length_px: float = 80.0
    bands: int = 4
    gap_px: int = 0
    texture_ratio: float = 0.0
    texture_reach_px: int = 5
    min_contrast: float = 0.02
    contrast_window_px: int = 7
    shade_soil_cut: bool = False


@dataclass(frozen=True)
class RegionParams:
    """The stand as a region (gaps between stalks included).

    Attributes
    ----------
    work_width_px : int
        Width the pipeline works at (the image is area-resampled to it); the mask is
        scaled back to the input size.
    denoise_px : float
        Opening (square, input pixels) of the crop-coloured mask that removes fine texture
        before the regions are formed (0 = off).
    join_width_px, join_height_px : float
        Closing of the crop-coloured mask into regions, pixels of the input image.
    min_seed_fraction : float
        A region is standing crop when this share of it is stalk pixels, [0, 1].
    stalk_seed_fraction : float
        A region with at least this share of stalk pixels but below ``min_seed_fraction``
        keeps only its stalks (`wheatnav.vision.shadow.weak_region_stalks`), [0, 1]; at or
        above ``min_seed_fraction`` it is off.
    foot_width_px : float
        Width (input pixels) over which a column's lowest stalk bounds the stand from below.
    foot_margin : float
        The stand may reach this share of the row's minimum stalk length below its lowest
        detected stalk (the broken lowest stretch of a stalk), [0, 2].
    close_width_px, close_height_px : float
        Final closing of the stand across the gaps between stalks, pixels of the input image.
    min_area_fraction : float
        Regions smaller than this fraction of the image are dropped.
    min_stalk_density, density_window : float, float
        The stand is kept only where at least ``min_stalk_density`` of a square of side
        ``density_window`` times the image width around a pixel are stalk pixels
        (`stages.sparse_stalks_cut`; 0 = off).
    """

    work_width_px: int = 320
    denoise_px: float = 0.0
    join_width_px: float = 5.0
    join_height_px: float = 5.0
    min_seed_fraction: float = 0.25
    stalk_seed_fraction: float = 0.05
    foot_width_px: float = 9.0
    foot_margin: float = 0.0
    close_width_px: float = 9.0
    close_height_px: float = 9.0
    min_area_fraction: float = 0.002
    min_stalk_density: float = 0.3
    density_window: float = 0.094


@dataclass(frozen=True)
class GeometryParams:
    """Turning the mask into steering, edge and end-of-field measurements.

    Attributes
    ----------
    min_crop_fraction : float
        ``crop_seen`` needs at least this fraction of the image.
    end_distance_m : float
        End-of-field cue: the crop ahead ends closer than this, metres.
    no_edge_end_m : float
        Without a visible edge, the cue is on when the nearest crop right of straight ahead
        stands farther than this (only the gap and a farther field are in view), metres.
    centre_band_fraction : float
        Width of the "straight ahead" column band, fraction of the image width.
    """

    min_crop_fraction: float = 0.005
    end_distance_m: float = 1.5
    no_edge_end_m: float = 2.0
    centre_band_fraction: float = 0.1


@dataclass(frozen=True)
class Profile:
    """All vision parameters (natural units); see the section dataclasses."""

    name: str = "default"
    colour: ColourParams = field(default_factory=ColourParams)
    lines: LineParams = field(default_factory=LineParams)
    region: RegionParams = field(default_factory=RegionParams)
    geometry: GeometryParams = field(default_factory=GeometryParams)


# section -> (dataclass, {key: (type, low, high, unit)}); ranges are inclusive.
SCHEMA: dict[str, tuple[type, dict[str, tuple]]] = {
    "colour": (ColourParams, {
        "hue_min_deg": (float, 0.0, 360.0, "deg"),
        "hue_max_deg": (float, 0.0, 360.0, "deg"),
        "plane_a": (float, -10.0, 10.0, ""),
        "plane_b": (float, -10.0, 10.0, ""),
        "plane_side": (str, ("above", "below"), None, ""),
        "score_weight_s": (float, -2.0, 2.0, ""),
        "score_weight_v": (float, -2.0, 2.0, ""),
        "soil_threshold": (float, -4.0, 4.0, "score"),
        "adaptive": (bool, None, None, ""),
        "adaptive_range": (float, 0.0, 4.0, "score"),
        "min_separability": (float, 0.0, 1.0, ""),
        "full_separability": (float, 0.0, 1.0, ""),
        "threshold_bands": (int, 1, 8, ""),
        "second_direction": (bool, None, None, ""),
        "second_direction_deg": (float, -180.0, 180.0, "deg"),
        "second_threshold": (float, -4.0, 4.0, "score"),
        "texture_ratio": (float, 0.0, 20.0, ""),
        "median_px": (int, 0, 9, "px"),
        "blur_px": (int, 0, 9, "px"),

        "texture_min": (float, 0.0, 255.0, ""),
        "texture_length_px": (int, 3, 99, "px"),
        "exposure_percentile": (float, 0.0, 100.0, "%"),
        "exposure_target": (float, 0.05, 1.0, ""),
        "greener_hue_gap_deg": (float, 0.0, 90.0, "deg"),
        "greener_chroma_gap": (float, 0.0, 0.5, ""),
        "greener_separability": (float, 0.0, 1.0, ""),
        "greener_min_share": (float, 0.0, 0.5, ""),
        "greener_bands": (int, 1, 8, ""),
        "greener_propagate": (bool, None, None, ""),
        "greener_min_separation": (float, 0.0, 10.0, ""),
        "green_max_deg": (float, 0.0, 360.0, "deg"),
        "greener_max_mixing": (float, 0.0, 1.0, ""),
        "greener_mixing_px": (int, 1, 31, "px"),
        "band_drop_max": (float, -1.0, 4.0, "score"),
        "crop_green_margin_deg": (float, 0.0, 90.0, "deg"),
        "crop_green_spread": (float, 0.0, 10.0, ""),
        "crop_green_noise": (float, 0.0, 10.0, ""),
        "crop_green_rows_px": (int, 1, 31, "px"),
        "crop_green_among_px": (int, 0, 64, "px"),
        "crop_green_group_rows": (int, 1, 4, "px"),
        "crop_green_sample": (bool, None, None, ""),
    }),
    "lines": (LineParams, {
        "tilt_deg": (float, 0.0, 45.0, "deg"),
        "min_length_px": (float, 1.0, 1000.0, "px"),
        "min_height_m": (float, 0.0, 5.0, "m"),
        "max_length_px": (float, 1.0, 2000.0, "px"),
        "bands": (int, 1, 16, ""),
        "gap_px": (int, 0, 10, "px"),
        "texture_ratio": (float, 0.0, 20.0, ""),
        "texture_reach_px": (int, 1, 31, "px"),
        "min_contrast": (float, 0.0, 1.0, ""),
        "contrast_window_px": (int, 1, 31, "px"),
        "shade_soil_cut": (bool, None, None, ""),
    }),
    "region": (RegionParams, {
        "work_width_px": (int, 64, 4096, "px"),
        "denoise_px": (float, 0.0, 50.0, "px"),
        "join_width_px": (float, 0.0, 200.0, "px"),
        "join_height_px": (float, 0.0, 200.0, "px"),
        "min_seed_fraction": (float, 0.0, 1.0, ""),
        "stalk_seed_fraction": (float, 0.0, 1.0, ""),
        "foot_width_px": (float, 0.0, 200.0, "px"),
        "foot_margin": (float, 0.0, 2.0, ""),
        "close_width_px": (float, 0.0, 200.0, "px"),
        "close_height_px": (float, 0.0, 200.0, "px"),
        "min_area_fraction": (float, 0.0, 0.5, ""),
        "min_stalk_density": (float, 0.0, 1.0, ""),
        "density_window": (float, 0.0, 1.0, ""),
    }),
    "geometry": (GeometryParams, {
        "min_crop_fraction": (float, 0.0, 1.0, ""),
        "end_distance_m": (float, 0.1, 50.0, "m"),
        "no_edge_end_m": (float, 0.1, 50.0, "m"),
        "centre_band_fraction": (float, 0.01, 1.0, ""),
    }),
}


_KINDS = {float: "float", int: "int", bool: "bool"}


def _spec(spec: tuple) -> Spec:
    """A `SCHEMA` row ``(type, low, high, unit)`` as a `wheatnav.schema.Spec` (``str``: choices in ``low``)."""
    typ, lo, hi, unit = spec
    if typ is str:
        return Spec("choice", tuple(lo), unit)
    return Spec(_KINDS[typ], None if typ is bool else (lo, hi), unit)


def profile_from_dict(data: dict, name: str = "custom") -> Profile:
    """Build a validated `Profile` from a nested dict (as parsed from TOML)."""
    if not isinstance(data, dict):
        raise ProfileError("profile: must be a table of sections")
    sections = {}
    for key in data:
        if key == "name":
            continue
        if key not in SCHEMA:
            raise ProfileError(f"{key}: unknown section (allowed: name, {', '.join(SCHEMA)})")
    for section, (cls, keys) in SCHEMA.items():
        raw = data.get(section, {})
        specs = {key: _spec(spec) for key, spec in keys.items()}
        sections[section] = cls(**check_table(section, raw, specs, ProfileError))
    lp = sections["lines"]
    if lp.max_length_px < lp.min_length_px:
        raise ProfileError(
            f"lines.max_length_px = {lp.max_length_px!r}: must be >= lines.min_length_px = {lp.min_length_px!r}")
    pname = data.get("name", name)
    if not isinstance(pname, str):
        raise ProfileError(f"name = {pname!r}: must be a string")
    return Profile(name=pname, **sections)


def profile_to_dict(profile: Profile) -> dict:
    """The profile as a nested dict (inverse of `profile_from_dict`)."""
    out: dict = {"name": profile.name}
    for section in SCHEMA:
        out[section] = dataclasses.asdict(getattr(profile, section))
    return out


def _embedded(name: str):
    return resources.files("wheatnav").joinpath("data", "profiles", f"{name}.toml")


def load_profile(path_or_name: str | Path | None = None) -> Profile:
    """Load a vision profile.

    Parameters
    ----------
    path_or_name : str or Path, optional
        A TOML file, or the name of an embedded profile (``"default"``); ``None`` is
        the default profile.

    Raises
    ------
    ProfileError
        One line naming the file or the bad key and its allowed range.
    """
    if path_or_name is None or str(path_or_name) == "default":
        text = _embedded("default").read_text("utf-8")
        label, name = "default", "default"
    else:
        p = Path(path_or_name)
        if not p.exists() and p.suffix == "" and not p.parent.parts:
            emb = _embedded(p.name)
            if emb.is_file():
                text, label, name = emb.read_text("utf-8"), p.name, p.name
            else:
                raise ProfileError(f"{path_or_name}: no such profile file or embedded profile")
        else:
            try:
                text = p.read_text("utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                raise ProfileError(f"{p}: cannot read profile ({exc.__class__.__name__}: {exc})") from None
            label, name = str(p), p.stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{label}: not valid TOML ({exc})") from None
    try:
        return profile_from_dict(data, name=name)
    except ProfileError as exc:
        raise ProfileError(f"{label}: {exc}") from None
