"""The look of the Rerun scene, as settings (no rerun import: the configuration reads it too)."""

from __future__ import annotations

from dataclasses import dataclass

RGB = tuple[int, int, int]


@dataclass(frozen=True)
class SceneStyle:
    """Sizes [m] and colours (RGB, shaded per vehicle) of the 3D scene: ``[view]`` settings.

    ``axis_length_m`` is the body triad's length; the other frames' triads are multiples of it
    (:data:`mavframes.sinks.rerun_scene.FRAMES`). ``span_m`` is the aircraft's drawn wingspan.
    ``triangle_m_per_mps`` scales the wind-triangle arrows: an arrow of ``V`` m/s is
    ``V * triangle_m_per_mps`` m long.
    """

    axis_length_m: float = 7.0
    span_m: float = 10.0
    triangle_m_per_mps: float = 1.0
    trail_width_ui: float = 1.5
    arrow_width_ui: float = 2.5
    camera_distance_m: float = 45.0  # the chase camera's distance from the first aircraft
    air_rgb: RGB = (255, 200, 60)  # the V_a arrow
    wind_rgb: RGB = (80, 170, 255)  # the V_w arrow
    ground_rgb: RGB = (80, 200, 120)  # the V_g arrow
    trail_rgb: RGB = (255, 255, 255)
