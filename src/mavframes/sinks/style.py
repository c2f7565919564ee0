"""The look of the Rerun scene, as settings (no rerun import: the configuration reads it too)."""

from __future__ import annotations

from dataclasses import dataclass

from mavframes.settings import setting, validate

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class SceneStyle:
    """Sizes [m] and colours (RGB, shaded per vehicle) of the 3D scene: ``[view]`` settings.

    ``axis_length_m`` is the body triad's length; the other frames' triads are multiples of it
    (:data:`mavframes.sinks.rerun_scene.FRAMES`). ``span_m`` is the aircraft's drawn wingspan.
    ``triangle_m_per_mps`` scales the wind-triangle arrows: an arrow of ``V`` m/s is
    ``V * triangle_m_per_mps`` m long.
    """

    axis_length_m: float = setting(
        7.0, gt=0, doc="The body triad's length [m]; the other frames' triads are multiples of it."
    )
    span_m: float = setting(10.0, gt=0, doc="The aircraft model's drawn wingspan [m].")
    triangle_m_per_mps: float = setting(
        1.0, gt=0, doc="Wind-triangle arrows: metres drawn per m/s [m per m/s]."
    )
    trail_width_ui: float = setting(1.5, gt=0, doc="The flight path's width [UI points].")
    arrow_width_ui: float = setting(2.5, gt=0, doc="The arrows' width [UI points].")
    camera_distance_m: float = setting(
        45.0, gt=0, doc="The chase camera's distance from the aircraft [m]."
    )
    air_rgb: RGB = setting((255, 200, 60), ge=0, le=255, doc="The V_a arrow's colour (RGB).")
    wind_rgb: RGB = setting((80, 170, 255), ge=0, le=255, doc="The V_w arrow's colour (RGB).")
    ground_rgb: RGB = setting((80, 200, 120), ge=0, le=255, doc="The V_g arrow's colour (RGB).")
    trail_rgb: RGB = setting((255, 255, 255), ge=0, le=255, doc="The flight path's colour (RGB).")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ViewConfig(SceneStyle):
    """``[view]``: the scene's look, and how steadily it moves live."""

    live_delay_s: float = setting(
        0.35,
        ge=0,
        le=10,
        doc="Live: each sample is shown this long [s] after it arrived, one at a time, so the"
        " scene moves smoothly although samples are derived in batches; 0 shows each batch at"
        " once.",
    )
