"""Pinhole camera on a vehicle: pixel <-> ground-plane transforms and apparent heights.

Conventions
-----------
World: local metric ENU, x east, y north, z up (metres). A vehicle pose is
``Pose2D(x_m, y_m, heading_rad)`` with heading counter-clockwise from +x.
Camera frame: OpenCV (x right, y down, z forward). Pixel coordinates are
(rows, cols) with integer values at pixel centres.
With ``pose=None`` the transforms work in the vehicle frame: x forward, y left,
origin on the ground below the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """Vehicle pose on the ground plane.

    Attributes
    ----------
    x_m, y_m : float
        Position of the camera's foot point in world metres (ENU).
    heading_rad : float
        Heading, counter-clockwise from the +x (east) axis, radians.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera mounted on the vehicle.

    Parameters
    ----------
    height_m : float
        Mount height of the optical centre above the ground, metres (0.2-3).
    pitch_deg : float
        Downward tilt of the optical axis below the horizontal, degrees (-10 to 80).
    yaw_deg : float
        Yaw of the optical axis relative to the vehicle heading, degrees,
        positive to the left (counter-clockwise).
    hfov_deg : float
        Horizontal field of view, degrees (20-150). Ignored when ``camera_matrix`` is given.
    width, height : int
        Image size in pixels.
    camera_matrix : tuple of 9 floats, optional
        OpenCV intrinsics K, row-major. Overrides ``hfov_deg``.
    dist_coeffs : tuple of floats, optional
        OpenCV distortion coefficients (k1, k2, p1, p2[, k3...]).
    forward_m : float
        Mount position ahead of the vehicle reference point, metres.
    left_m : float
        Mount position left of the vehicle centreline, metres (negative = right).
    """

    height_m: float = 1.2
    pitch_deg: float = 20.0
    yaw_deg: float = 0.0
    hfov_deg: float = 65.0
    width: int = 640
    height: int = 480
    camera_matrix: tuple[float, ...] | None = None
    dist_coeffs: tuple[float, ...] | None = None
    forward_m: float = 0.0
    left_m: float = 0.0
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not (0.05 <= self.height_m <= 10.0):
            raise ValueError(f"camera.height_m={self.height_m!r}: must be in [0.05, 10] m")
        if not (-30.0 <= self.pitch_deg <= 89.0):
            raise ValueError(f"camera.pitch_deg={self.pitch_deg!r}: must be in [-30, 89] deg")
        if not (1.0 <= self.hfov_deg <= 170.0):
            raise ValueError(f"camera.hfov_deg={self.hfov_deg!r}: must be in [1, 170] deg")
        if int(self.width) != self.width or int(self.height) != self.height:
            raise ValueError(f"camera size {self.width!r}x{self.height!r}: must be integers")
        if not (8 <= self.width <= 8192 and 8 <= self.height <= 8192):
            raise ValueError(f"camera size {self.width}x{self.height}: must be 8-8192 px each")
        if self.camera_matrix is not None and len(self.camera_matrix) != 9:
            raise ValueError("camera.camera_matrix: must have 9 values (row-major 3x3)")

    # ------------------------------------------------------------------ intrinsics
    @cached_property
    def K(self) -> np.ndarray:
        """Intrinsic matrix, shape (3, 3), float64, pixels."""
        if self.camera_matrix is not None:
            return np.asarray(self.camera_matrix, dtype=np.float64).reshape(3, 3)
        f = self.focal_px
        return np.array(
            [[f, 0.0, (self.width - 1) / 2.0], [0.0, f, (self.height - 1) / 2.0], [0, 0, 1.0]]
        )

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (fx)."""
        if self.camera_matrix is not None:
            return float(self.camera_matrix[0])
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view, degrees."""
        fy = self.K[1, 1]
        return math.degrees(2.0 * math.atan((self.height / 2.0) / fy))

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same camera at another resolution (intrinsics scaled)."""
        K = None
        if self.camera_matrix is not None:
            sx, sy = width / self.width, height / self.height
            k = self.K
            K = (k[0, 0] * sx, 0.0, (k[0, 2] + 0.5) * sx - 0.5, 0.0, k[1, 1] * sy,
                 (k[1, 2] + 0.5) * sy - 0.5, 0.0, 0.0, 1.0)
        return replace(self, width=int(width), height=int(height), camera_matrix=K)

    # ------------------------------------------------------------------ extrinsics
    def rotation_world_to_camera(self, pose: Pose2D | None = None) -> np.ndarray:
        """Rotation taking world vectors into the camera frame, shape (3, 3).

        Rows are the camera's right, down and forward axes in world coordinates.
        """
        psi = (pose.heading_rad if pose is not None else 0.0) + math.radians(self.yaw_deg)
        th = math.radians(self.pitch_deg)
        fwd = np.array([math.cos(th) * math.cos(psi), math.cos(th) * math.sin(psi), -math.sin(th)])
        right = np.array([math.sin(psi), -math.cos(psi), 0.0])
        down = np.cross(fwd, right)
        return np.stack([right, down, fwd])

    def position_world(self, pose: Pose2D | None = None) -> np.ndarray:
        """Optical centre in world (or vehicle) coordinates, shape (3,), metres."""
        if pose is None:
            return np.array([self.forward_m, self.left_m, self.height_m])
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        return np.array([
            pose.x_m + c * self.forward_m - s * self.left_m,
            pose.y_m + s * self.forward_m + c * self.left_m,
            self.height_m,
        ])

    # ------------------------------------------------------------------ rays
    def _normalised_coords(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = np.asarray(rows, dtype=np.float64)
        cols = np.asarray(cols, dtype=np.float64)
        if self.dist_coeffs is not None and any(self.dist_coeffs):
            import cv2

            pts = np.stack([cols.ravel(), rows.ravel()], axis=-1).reshape(-1, 1, 2)
            und = cv2.undistortPoints(pts, self.K, np.asarray(self.dist_coeffs, dtype=np.float64))
            und = und.reshape(-1, 2)
            return und[:, 0].reshape(cols.shape), und[:, 1].reshape(rows.shape)
        K = self.K
        return (cols - K[0, 2]) / K[0, 0], (rows - K[1, 2]) / K[1, 1]

    def pixel_to_ray(self, rows, cols, pose: Pose2D | None = None) -> np.ndarray:
        """Unit line-of-sight directions of pixels.

        Parameters
        ----------
        rows, cols : array_like
            Pixel coordinates (any matching shape, float allowed).
        pose : Pose2D, optional
            Vehicle pose; ``None`` gives vehicle-frame directions.

        Returns
        -------
        ndarray, shape ``rows.shape + (3,)``, float64
            Unit directions in world (or vehicle) coordinates.
        """
        xn, yn = self._normalised_coords(rows, cols)
        d_cam = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
        d = d_cam @ self.rotation_world_to_camera(pose)  # R^T d_cam, row-vector form
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def pixel_rays(self, pose: Pose2D | None = None) -> np.ndarray:
        """Line-of-sight directions of every pixel centre, shape (height, width, 3), float32."""
        key = ("rays_cam",)
        d_cam = self._cache.get(key)
        if d_cam is None:
            rows, cols = np.mgrid[0 : self.height, 0 : self.width]
            xn, yn = self._normalised_coords(rows, cols)
            d_cam = np.stack([xn, yn, np.ones_like(xn)], axis=-1)
            d_cam /= np.linalg.norm(d_cam, axis=-1, keepdims=True)
            self._cache[key] = d_cam
        return (d_cam @ self.rotation_world_to_camera(pose)).astype(np.float32)

    # ------------------------------------------------------------------ ground plane
    def pixel_to_ground(self, rows, cols, pose: Pose2D | None = None, z_m: float = 0.0):
        """Intersect pixel lines of sight with the horizontal plane ``z = z_m``.

        Returns
        -------
        x, y : ndarray, float64, metres
            World (or vehicle-frame: forward, left) coordinates; NaN where the
            line of sight does not meet the plane in front of the camera
            (at or above the horizon).
        """
        d = self.pixel_to_ray(rows, cols, pose)
        c = self.position_world(pose)
        dz = d[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z_m - c[2]) / dz
        t = np.where((dz < -1e-9) & (t > 0), t, np.nan)
        return c[0] + t * d[..., 0], c[1] + t * d[..., 1]

    def world_to_pixel(self, points, pose: Pose2D | None = None):
        """Project world points into the image.

        Parameters
        ----------
        points : array_like, shape (..., 3)
            World (or vehicle-frame) points, metres.

        Returns
        -------
        rows, cols : ndarray, float64
            Pixel coordinates; NaN for points behind the camera.
        """
        p = np.asarray(points, dtype=np.float64)
        pc = (p - self.position_world(pose)) @ self.rotation_world_to_camera(pose).T
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = np.where(z > 1e-9, pc[..., 0] / z, np.nan)
            yn = np.where(z > 1e-9, pc[..., 1] / z, np.nan)
        if self.dist_coeffs is not None and any(self.dist_coeffs):
            xn, yn = _distort(xn, yn, self.dist_coeffs)
        K = self.K
        return K[1, 1] * yn + K[1, 2], K[0, 0] * xn + K[0, 2]

    def ground_to_pixel(self, x, y, pose: Pose2D | None = None, z_m: float = 0.0):
        """Project ground points ``(x, y, z_m)`` to pixel (rows, cols); see `world_to_pixel`."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        return self.world_to_pixel(np.stack([x, y, np.full_like(x, z_m)], axis=-1), pose)

    # ------------------------------------------------------------------ heights
    def apparent_height_px(self, object_height_m, distance_m):
        """Image height of a vertical object standing on the ground straight ahead.

        Parameters
        ----------
        object_height_m : float or ndarray
            Height of the object above the ground, metres.
        distance_m : float or ndarray
            Horizontal distance from the camera's foot point along the vehicle's heading, metres
        (camera yaw taken as zero).

        Returns
        -------
        float or ndarray
            Height in pixels between the images of its foot and its top
            (equals ``f * h / d`` for a level camera).
        """
        h = np.asarray(object_height_m, dtype=np.float64)
        d = np.asarray(distance_m, dtype=np.float64)
        th = math.radians(self.pitch_deg)
        fy = self.K[1, 1]

        def row(z):
            # Vertical image coordinate of point (d, 0, z) in the vehicle frame.
            dz = z - self.height_m
            zc = d * math.cos(th) - dz * math.sin(th)
            yc = -(d * math.sin(th) + dz * math.cos(th))
            return fy * yc / zc

        out = row(0.0) - row(h)
        return float(out) if out.ndim == 0 else out

    def horizon_row(self) -> float:
        """Image row of the horizon (may lie outside the image)."""
        return self.K[1, 2] - self.K[1, 1] * math.tan(math.radians(self.pitch_deg))

    def to_dict(self) -> dict:
        """Camera parameters as a JSON-ready dict (with K)."""
        return {
            "height_m": self.height_m,
            "pitch_deg": self.pitch_deg,
            "yaw_deg": self.yaw_deg,
            "hfov_deg": self.hfov_deg,
            "width": self.width,
            "height": self.height,
            "forward_m": self.forward_m,
            "left_m": self.left_m,
            "camera_matrix": [float(v) for v in self.K.ravel()],
            "dist_coeffs": list(self.dist_coeffs) if self.dist_coeffs else None,
        }


def _distort(xn, yn, coeffs):
    k = list(coeffs) + [0.0] * (8 - len(coeffs))
    k1, k2, p1, p2, k3 = k[:5]
    r2 = xn * xn + yn * yn
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return xd, yd
