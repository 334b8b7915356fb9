"""Static sizes of the top-down map and the camera (a frozen, hashable jit static argument)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from objnav_jax.maps._checks import MapInputError

__all__ = ["MapSpec"]


@dataclass(frozen=True)
class MapSpec:
    """Map, camera and fusion sizes. Hashable: pass it as a static argument of jitted functions.

    rows, cols               N, M cells; the episode origin is cell (rows // 2, cols // 2)
    resolution_m             metres per cell
    num_channels             C (0 obstacle, 1 explored, 2 current location, 3 visited, 4.. categories)
    width, height, hfov_deg  the pinhole depth camera (square pixels, principal point at the centre)
    camera_height_m          level camera above the floor
    min_depth_m, max_depth_m depth clip range; a pixel at max_depth_m saw nothing
    obstacle_min_height_m,   points with floor height in [min, max] are obstacles
    obstacle_max_height_m
    floor_band_m             labelled points at or below this height are floor, not objects
    location_radius_cells    channel 2 marks the (2r+1)^2 square around the agent's cell
    explored_radius_m        cells within this radius of the start are explored by init_map
    """

    rows: int = 600
    cols: int = 600
    resolution_m: float = 0.05
    num_channels: int = 20
    width: int = 160
    height: int = 120
    hfov_deg: float = 79.0
    camera_height_m: float = 0.88
    min_depth_m: float = 0.5
    max_depth_m: float = 5.0
    obstacle_min_height_m: float = 0.25
    obstacle_max_height_m: float = 0.88
    floor_band_m: float = 0.1
    location_radius_cells: int = 1
    explored_radius_m: float = 0.5

    def __post_init__(self) -> None:
        if self.rows < 8 or self.cols < 8:
            raise MapInputError(f"MapSpec: map of {self.rows} x {self.cols} cells is too small (>= 8 x 8)")
        if self.width < 1 or self.height < 1:
            raise MapInputError(f"MapSpec: camera image {self.width} x {self.height} must be positive")
        if not 0.0 < self.hfov_deg < 180.0:
            raise MapInputError(f"MapSpec: hfov_deg {self.hfov_deg} must be in (0, 180)")
        if not 0.0 <= self.min_depth_m < self.max_depth_m:
            raise MapInputError("MapSpec: need 0 <= min_depth_m < max_depth_m")
        if self.obstacle_min_height_m >= self.obstacle_max_height_m:
            raise MapInputError("MapSpec: obstacle_min_height_m must be below obstacle_max_height_m")
        if self.num_channels < 5:
            raise MapInputError(f"MapSpec: num_channels {self.num_channels} leaves no category channel")
        if self.resolution_m <= 0.0:
            raise MapInputError(f"MapSpec: resolution_m {self.resolution_m} must be positive")

    # ------------------------------------------------------------------ derived sizes

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: (width / 2) / tan(hfov / 2)."""
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def view_radius_m(self) -> float:
        """Radius of the smallest circle holding the view cone (apex at the camera, z <= max_depth).

        The cone's ground footprint is the triangle apex, (max_depth, +-max_depth tan(hfov/2)).
        For hfov < 90 deg it is acute and its circumcircle is the smallest; otherwise the circle
        on the far edge is."""
        half = math.radians(self.hfov_deg) / 2.0
        if half < math.pi / 4.0:
            return self.max_depth_m / (2.0 * math.cos(half) ** 2)
        return self.max_depth_m * math.tan(half)

    @property
    def view_center_m(self) -> float:
        """Distance along the heading from the camera to the centre of that circle (metres)."""
        half = math.radians(self.hfov_deg) / 2.0
        return self.view_radius_m if half < math.pi / 4.0 else self.max_depth_m

    @property
    def window_shape(self) -> tuple[int, int]:
        """(rows, cols) of the update window: the view circle, the agent's location square and a
        margin of 2 cells on each side, at most the map size. 174 x 174 for the defaults."""
        side = 2 * math.ceil(self.view_radius_m / self.resolution_m) + 2 * self.location_radius_cells + 4
        return min(side, self.rows), min(side, self.cols)
