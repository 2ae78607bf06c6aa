"""Camera models: 3D points in the camera optical frame <-> pixels.

The optical frame is x right, y down, z forward (REP 103). Pixel coordinates follow OpenCV: the
centre of the top-left pixel is (0, 0), so pixel ``(col, row)`` covers
``u in [col - 0.5, col + 0.5)``; a projected point lies inside the image when
``-0.5 <= u < width - 0.5`` and ``-0.5 <= v < height - 0.5`` (TA-Mapping Eq. 5), and its pixel
index is ``floor(uv + 0.5)``.

Every model has ``project(points_cam) -> (uv, valid)`` and ``unproject(uv) -> (rays, valid)``,
vectorised over N points. Where a point is outside a model's mathematical domain (behind the
camera, beyond the radius where a distortion polynomial folds back) its uv / ray is NaN; a point
inside the domain but outside the image keeps its finite uv and is only marked not valid.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.records import CameraInfoRecord
from anomap.errors import CalibrationError, InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

PinholeDistortion = Literal["none", "plumb_bob", "rational_polynomial", "equidistant"]

SUPPORTED_DISTORTION_MODELS: tuple[str, ...] = (
    "none",
    "plumb_bob",
    "rational_polynomial",
    "equidistant",
)

# Number of coefficients per model, in ROS CameraInfo order.
_N_COEFFS: dict[str, int] = {"none": 0, "plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}

# The inverse of a distortion is found per point by Newton's method. It stops when the step
# (the error estimate, in normalised image coordinates or radians; 1e-12 is ~1e-9 px at
# f = 1000 px) is below _NEWTON_TOL, which quadratic convergence reaches in < 10 steps; the cap
# only stops points that never converge. _RESIDUAL_TOL guards against a false stop.
_NEWTON_TOL = 1e-12
_RESIDUAL_TOL = 1e-9
_NEWTON_MAX_ITER = 100
_MAX_BACKTRACK = 30
# The valid domain ends where the radial map's slope (magnification) falls to _MIN_SLOPE, just
# before the fold: there 1 px spans ~1000 px of the undistorted image, the inverse loses 3
# digits per decade closer, and a pixel's ray is no longer well defined.
_MIN_SLOPE = 1e-3
# Plumb_bob/rational models are trusted up to r^2 = X^2/Z^2 + Y^2/Z^2 = 1e4 (89.4 deg off axis):
# the polynomials are fitted to the image, and far beyond it they mean nothing.
_MAX_RATIONAL_S = 1e4


@runtime_checkable
class CameraModel(Protocol):
    """What the labeling and mapping stages need from any camera model."""

    @property
    def width(self) -> int: ...

    @property
    def height(self) -> int: ...

    @property
    def K(self) -> FloatArray:
        """(3, 3) float64 ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` of the model's intrinsics."""
        ...

    def project(self, points_cam: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """points_cam: (N, 3) optical frame -> uv: (N, 2) float64 px, valid: (N,) bool.

        valid: in front of the camera, inside the model's domain and inside the image.
        """
        ...

    def unproject(self, uv: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """uv: (N, 2) px -> rays: (N, 3) unit float64 optical frame, valid: (N,) bool."""
        ...

    def scaled(self, factor: float) -> CameraModel:
        """The same camera for the image resized by ``factor`` (e.g. 0.5 for half size)."""
        ...


def inside_image(uv: ArrayLike, width: int, height: int) -> BoolArray:
    """True where ``uv: (N, 2)`` px falls on a pixel of a ``width`` x ``height`` image.

    Pixel ``(col, row)`` covers ``[col - 0.5, col + 0.5) x [row - 0.5, row + 0.5)`` (OpenCV);
    NaN is outside. Returns (N,) bool.
    """
    a = np.asarray(uv, dtype=np.float64)
    u = a[:, 0]
    v = a[:, 1]
    out: BoolArray = (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)
    return out


def _points(points_cam: ArrayLike) -> FloatArray:
    p = np.asarray(points_cam, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        msg = f"points_cam must be (N, 3) in the camera optical frame, got shape {p.shape}"
        raise InputError(msg)
    return p


def _pixels(uv: ArrayLike) -> FloatArray:
    a = np.asarray(uv, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2:
        msg = f"uv must be (N, 2) pixel coordinates, got shape {a.shape}"
        raise InputError(msg)
    return a


def _K(fx: float, fy: float, cx: float, cy: float) -> FloatArray:
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)


def _check_intrinsics(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> None:
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        msg = f"image size must be positive integers, got {width} x {height}; check rig/CameraInfo"
        raise CalibrationError(msg)
    if not all(math.isfinite(v) for v in (fx, fy, cx, cy)) or fx <= 0 or fy <= 0:
        msg = (
            f"focal lengths must be finite and > 0 (got fx={fx}, fy={fy}, cx={cx}, cy={cy}); "
            "the camera is uncalibrated: calibrate it or give the intrinsics in the rig"
        )
        raise CalibrationError(msg)


def _scaled_size(width: int, height: int, factor: float) -> tuple[int, int, float, float]:
    """New size and the per-axis scale that cv2.resize(dsize=...) really applies."""
    if not math.isfinite(factor) or factor <= 0:
        msg = f"scale factor must be > 0, got {factor}"
        raise InputError(msg)
    w = max(1, round(width * factor))
    h = max(1, round(height * factor))
    return w, h, w / width, h / height


# Where the end of a valid domain is searched: s = r^2 (or theta^2) up to 1e4, on a log grid
# fine enough to catch any fold of a calibrated lens, then refined by Brent's method (np.roots
# is not used: tiny leading coefficients wreck its accuracy).
_FOLD_SEARCH_S = np.concatenate([[0.0], np.geomspace(1e-6, _MAX_RATIONAL_S, 4000)])


def _first_nonpositive(poly: np.polynomial.Polynomial, s_max: float) -> float:
    """Smallest s in [0, s_max] with ``poly(s) <= 0`` (poly(0) > 0), or s_max when none."""
    from scipy.optimize import brentq

    grid = np.append(_FOLD_SEARCH_S[s_max > _FOLD_SEARCH_S], s_max)
    vals = poly(grid)
    hits = np.flatnonzero(vals <= 0)
    if hits.size == 0:
        return s_max
    i = int(hits[0])
    if vals[i] == 0 or i == 0:
        return float(grid[i])
    return float(brentq(poly, grid[i - 1], grid[i], xtol=1e-15, rtol=1e-14))


def _solve_increasing(
    f_df: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    target: FloatArray,
    hi: float,
) -> tuple[FloatArray, BoolArray]:
    """Root r in [0, hi] of ``f(r) = target`` for f increasing there, per element.

    Newton's method safeguarded by bisection on the bracket [lo, hi] it keeps per point, so it
    converges also next to the end of the domain, where the slope goes to zero and plain
    Newton overshoots onto the folded branch. target: (N,); returns r (N,), converged (N,).
    """
    r = np.minimum(target, 0.5 * hi)
    lo = np.zeros_like(target)
    up = np.full_like(target, hi)
    done = np.zeros(target.shape, dtype=bool)
    active = np.flatnonzero(np.isfinite(target) & (target >= 0))
    with np.errstate(all="ignore"):
        for _ in range(_NEWTON_MAX_ITER):
            if active.size == 0:
                break
            ra = r[active]
            f, df = f_df(ra)
            f = f - target[active]
            lo_a = np.where(f < 0, ra, lo[active])
            up_a = np.where(f < 0, up[active], ra)
            new = ra - f / df
            # new == ra is convergence, not a reason to bisect.
            bisect = ~np.isfinite(new) | (new < lo_a) | (new > up_a)
            new[bisect] = 0.5 * (lo_a[bisect] + up_a[bisect])
            lo[active], up[active], r[active] = lo_a, up_a, new
            conv = (np.abs(new - ra) < _NEWTON_TOL) | (f == 0)
            done[active[conv]] = True
            active = active[~conv]
    return r, done


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    """Pinhole camera with the distortion models of ROS sensor_msgs/CameraInfo.

    fx, fy, cx, cy: px. D: coefficients in ROS order for ``distortion_model``:
    - ``none``: ().
    - ``plumb_bob``: (k1, k2, p1, p2, k3); 4 coefficients are accepted and k3 = 0 appended.
    - ``rational_polynomial``: (k1, k2, p1, p2, k3, k4, k5, k6), exactly 8.
    - ``equidistant``: (k1, k2, k3, k4), exactly 4.
    With normalised coordinates ``x = X/Z, y = Y/Z`` and ``r^2 = x^2 + y^2`` (OpenCV
    "Camera Calibration and 3D Reconstruction", calib3d, ``projectPoints``; the ROS CameraInfo
    docs name the same models):
    ``x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
    + 2 p1 x y + p2 (r^2 + 2 x^2)`` and ``y' = ... + p1 (r^2 + 2 y^2) + 2 p2 x y``
    (plumb_bob: k4 = k5 = k6 = 0); ``u = fx x' + cx``, ``v = fy y' + cy``.
    ``equidistant`` is OpenCV's fisheye model (Kannala & Brandt 2006): ``theta = atan(r)``,
    ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)``,
    ``x' = (theta_d / r) x``.

    Valid domain: Z > 0, and the undistorted radius (theta for equidistant) below
    ``max_radius``, where the slope of the radial map ``r -> r'`` first falls to 1e-3; with
    tangential terms also ``det d(x', y')/d(x, y) > 1e-3``. Past the fold a distortion
    polynomial maps far-off-axis points back into the image, which would paint the map with
    pixels that never saw them (a common cause of ghost colours with wide plumb_bob lenses).
    The determinant test is local: a lens whose radial map is almost flat somewhere *and* has
    strong tangential terms can still map two rays to one pixel; unproject gives the one
    nearer the axis. plumb_bob/rational are trusted up to r = 100 (89.4 deg off axis).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion_model: PinholeDistortion = "none"
    D: tuple[float, ...] = ()
    # Derived in __post_init__: 8 rational coefficients (k1, k2, p1, p2, k3, k4, k5, k6) or
    # 4 fisheye ones, and the squared limit of the valid domain (r^2, or theta^2 for fisheye).
    _coeffs: FloatArray = field(init=False, repr=False, compare=False)
    _limit_sq: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)
        model = self.distortion_model
        if model not in _N_COEFFS:
            msg = (
                f"distortion model {model!r} is not supported; supported: "
                f"{', '.join(SUPPORTED_DISTORTION_MODELS)} (and DoubleSphereCamera)"
            )
            raise CalibrationError(msg)
        D = tuple(float(d) for d in self.D)
        if not all(math.isfinite(d) for d in D):
            msg = f"distortion coefficients must be finite, got {D}"
            raise CalibrationError(msg)
        if model == "none" and any(D):
            msg = f"distortion model 'none' takes no coefficients, got {D}; name the model"
            raise CalibrationError(msg)
        if model == "none":
            D = ()
        if model == "plumb_bob" and len(D) == 4:
            D = (*D, 0.0)
        if len(D) != _N_COEFFS[model]:
            extra = " (or 4, k3 = 0)" if model == "plumb_bob" else ""
            msg = (
                f"distortion model {model!r} needs {_N_COEFFS[model]} coefficients{extra} in ROS "
                f"order, got {len(D)}: {D}; fix the calibration file or the CameraInfo"
            )
            raise CalibrationError(msg)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "D", D)
        P = np.polynomial.Polynomial
        if model == "equidistant":
            coeffs = np.array(D, dtype=np.float64)
            k1, k2, k3, k4 = D
            # d theta_d / d theta in s = theta^2; Z > 0 also bounds theta below 90 deg.
            slope = P([1.0, 3 * k1, 5 * k2, 7 * k3, 9 * k4])
            limit_sq = _first_nonpositive(slope - _MIN_SLOPE, (math.pi / 2) ** 2)
        elif model in ("plumb_bob", "rational_polynomial"):
            coeffs = np.zeros(8, dtype=np.float64)
            coeffs[: len(D)] = D
            k1, k2, _, _, k3, k4, k5, k6 = coeffs
            num = P([1.0, k1, k2, k3])
            den = P([1.0, k4, k5, k6])
            s = P([0.0, 1.0])
            # d(r num/den)/dr = slope / den^2 in s = r^2; a root of den is a pole of the model.
            slope = num * den + 2 * s * (num.deriv() * den - num * den.deriv())
            s_pole = _first_nonpositive(den, _MAX_RATIONAL_S)
            limit_sq = _first_nonpositive(slope - _MIN_SLOPE * den * den, s_pole)
        else:
            coeffs = np.zeros(0, dtype=np.float64)
            limit_sq = math.inf
        object.__setattr__(self, "_coeffs", coeffs)
        object.__setattr__(self, "_limit_sq", float(limit_sq))

    # -- constructors ---------------------------------------------------------------------

    @classmethod
    def from_fov(
        cls, width: int, height: int, *, hfov_deg: float, vfov_deg: float
    ) -> PinholeCamera:
        """Ideal pinhole from the fields of view, TA-Mapping Eq. 4.

        ``fx = width / (2 tan(hfov/2))``, ``cx = width / 2``, likewise fy, cy from height and
        vfov; no distortion. Used for thermal and acoustic cameras that state only a FOV.
        """
        for name, fov in (("hfov_deg", hfov_deg), ("vfov_deg", vfov_deg)):
            if not math.isfinite(fov) or not 0.0 < fov < 180.0:
                msg = f"{name} must be in (0, 180) degrees for a pinhole camera, got {fov}"
                raise CalibrationError(msg)
        fx = width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))
        fy = height / (2.0 * math.tan(math.radians(vfov_deg) / 2.0))
        return cls(width, height, fx, fy, width / 2.0, height / 2.0)

    @classmethod
    def from_camera_info(
        cls, info: CameraInfoRecord, *, image: Literal["raw", "rectified"] = "raw"
    ) -> PinholeCamera:
        """Model of the camera a sensor_msgs/CameraInfo describes.

        image="raw" (``image_raw``): K and D with ``distortion_model`` (an empty model name
        with no or all-zero D is read as "none"). image="rectified" (``image_rect``): the
        undistorted projection ``P[:, :3]``, no distortion; only for a monocular rectification
        (R = I), since a stereo R rotates the rectified frame away from the optical frame.
        Raises CalibrationError for uncalibrated (K = 0), skewed or unsupported calibrations.
        """
        where = f"CameraInfo of {info.frame_id!r}"
        if info.width <= 0 or info.height <= 0:
            msg = f"{where} has image size {info.width} x {info.height}; give the size in the rig"
            raise CalibrationError(msg)
        try:
            K = np.asarray(info.K, dtype=np.float64).reshape(3, 3)
            D = np.asarray(info.D, dtype=np.float64).reshape(-1)
            R = np.asarray(info.R, dtype=np.float64).reshape(3, 3)
            Pm = np.asarray(info.P, dtype=np.float64).reshape(3, 4)
        except ValueError as err:
            msg = f"{where} has malformed K/D/R/P ({err}); K needs 9, R 9 and P 12 values"
            raise CalibrationError(msg) from err
        if image == "rectified":
            if not np.allclose(R, np.eye(3), atol=1e-9):
                msg = (
                    f"{where} has a stereo rectification R != I; use the raw image with K, D, "
                    "or fold R into the extrinsics of the rectified frame"
                )
                raise CalibrationError(msg)
            K = Pm[:, :3]
            model = "none"
            D = np.zeros(0)
        else:
            model = info.distortion_model.strip()
            if model == "" and not np.any(D):
                model = "none"
        if not np.any(K):
            msg = (
                f"{where} is uncalibrated (K is all zeros); calibrate the camera or give "
                "the intrinsics in the rig"
            )
            raise CalibrationError(msg)
        if K[0, 1] != 0.0 or not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
            msg = (
                f"{where} has a skewed or non-standard K {K.tolist()}; anomap models "
                "K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]: recalibrate without skew"
            )
            raise CalibrationError(msg)
        if model not in _N_COEFFS:
            msg = (
                f"{where} uses distortion model {model!r}, which anomap does not support; "
                f"supported: {', '.join(SUPPORTED_DISTORTION_MODELS)}; recalibrate with one of "
                "them or give a double-sphere calibration in the rig"
            )
            raise CalibrationError(msg)
        return cls(
            info.width,
            info.height,
            float(K[0, 0]),
            float(K[1, 1]),
            float(K[0, 2]),
            float(K[1, 2]),
            distortion_model=cast(PinholeDistortion, model),
            D=tuple(float(d) for d in D),
        )

    # -- model ----------------------------------------------------------------------------

    @property
    def K(self) -> FloatArray:
        """(3, 3) float64 intrinsic matrix."""
        return _K(self.fx, self.fy, self.cx, self.cy)

    @property
    def max_radius(self) -> float:
        """Largest undistorted radius ``r = |(X, Y)| / Z`` (``theta`` in rad for equidistant)
        inside the valid domain; inf when unbounded."""
        return math.sqrt(self._limit_sq)

    def scaled(self, factor: float) -> PinholeCamera:
        """The camera for the image resized by ``factor`` with cv2.resize.

        Pixel centres map as ``u' = s (u + 0.5) - 0.5`` with the per-axis scale ``s`` of the
        rounded new size; distortion acts on normalised coordinates and is unchanged.
        """
        w, h, sx, sy = _scaled_size(self.width, self.height, factor)
        return PinholeCamera(
            w,
            h,
            self.fx * sx,
            self.fy * sy,
            sx * (self.cx + 0.5) - 0.5,
            sy * (self.cy + 0.5) - 0.5,
            self.distortion_model,
            self.D,
        )

    def distort(self, xy: ArrayLike) -> FloatArray:
        """Distorted normalised coordinates from undistorted ones (no domain check).

        xy: (N, 2) float64, ``(X/Z, Y/Z)``. Returns (N, 2) float64 ``(x', y')`` as in the class
        docstring, so that ``u = fx x' + cx``.
        """
        a = np.asarray(xy, dtype=np.float64)
        x = a[:, 0]
        y = a[:, 1]
        if self.distortion_model == "none":
            return a.copy()
        if self.distortion_model == "equidistant":
            r = np.hypot(x, y)
            th = np.arctan(r)
            scale = self._fisheye_scale(th, r)
            return np.stack([x * scale, y * scale], axis=1)
        xd, yd = self._rational(x, y)[:2]
        return np.stack([xd, yd], axis=1)

    def _fisheye_scale(self, theta: FloatArray, r: FloatArray) -> FloatArray:
        """theta_d / r, with its limit 1 on the axis."""
        k1, k2, k3, k4 = self._coeffs
        t2 = theta * theta
        theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
        with np.errstate(divide="ignore", invalid="ignore"):
            out: FloatArray = np.where(r > 0, theta_d / r, 1.0)
        return out

    def _rational(
        self, x: FloatArray, y: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Distorted (x', y') and the Jacobian entries d(x', y')/d(x, y)."""
        k1, k2, p1, p2, k3, k4, k5, k6 = self._coeffs
        s = x * x + y * y
        num = 1.0 + s * (k1 + s * (k2 + s * k3))
        den = 1.0 + s * (k4 + s * (k5 + s * k6))
        dnum = k1 + s * (2.0 * k2 + s * 3.0 * k3)
        dden = k4 + s * (2.0 * k5 + s * 3.0 * k6)
        radial = num / den
        dradial = (dnum * den - num * dden) / (den * den)  # d radial / d s
        xy = x * y
        xd = x * radial + 2.0 * p1 * xy + p2 * (s + 2.0 * x * x)
        yd = y * radial + p1 * (s + 2.0 * y * y) + 2.0 * p2 * xy
        j_xx = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
        j_xy = 2.0 * xy * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        j_yy = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
        return xd, yd, j_xx, j_xy, j_xy, j_yy

    def project(self, points_cam: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Pixels of points in the optical frame.

        points_cam: (N, 3) float64, camera optical frame (x right, y down, z forward).
        Returns uv: (N, 2) float64 px (NaN outside the model's domain) and valid: (N,) bool
        (Z > 0, inside the valid distortion domain, inside the image).
        """
        p = _points(points_cam)
        X, Y, Z = p[:, 0], p[:, 1], p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = X / Z
            y = Y / Z
            if self.distortion_model == "equidistant":
                r_xy = np.hypot(X, Y)
                theta = np.arctan2(r_xy, Z)
                domain = (Z > 0) & (theta * theta < self._limit_sq)
                scale = self._fisheye_scale(theta, r_xy / Z)
                xd, yd = x * scale, y * scale
            elif self.distortion_model == "none":
                domain = Z > 0
                xd, yd = x, y
            else:
                xd, yd, j_xx, j_xy, j_yx, j_yy = self._rational(x, y)
                # Past the radial fold, or where tangential terms fold the map (det J <= 0),
                # far-off points land back inside the image.
                domain = (
                    (Z > 0)
                    & (x * x + y * y < self._limit_sq)
                    & (j_xx * j_yy - j_xy * j_yx > _MIN_SLOPE)
                )
        uv = np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy], axis=1)
        domain &= np.isfinite(uv).all(axis=1)
        uv[~domain] = np.nan
        return uv, domain & inside_image(uv, self.width, self.height)

    def unproject(self, uv: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Unit viewing rays of pixels, inverting the distortion by vectorised Newton iteration.

        uv: (N, 2) float64 px (pixels outside the image are inverted too; the model extends
        past the sensor). Returns rays: (N, 3) unit float64 in the optical frame (NaN where not
        valid) and valid: (N,) bool (finite, Newton converged, inside the valid domain).
        Inverse as in OpenCV ``undistortPoints`` / ``fisheye::undistortPoints``, but with
        Newton's method (analytic Jacobian) instead of their fixed-point loop, so that it
        converges to 1e-12 and reports points where it does not.
        """
        a = _pixels(uv)
        xd = (a[:, 0] - self.cx) / self.fx
        yd = (a[:, 1] - self.cy) / self.fy
        n = a.shape[0]
        if self.distortion_model == "none":
            x, y = xd, yd
            ok = np.isfinite(xd) & np.isfinite(yd)
            z = np.ones(n)
        elif self.distortion_model == "equidistant":
            x, y, z, ok = self._undistort_fisheye(xd, yd)
        else:
            x, y, ok = self._undistort_rational(xd, yd)
            z = np.ones(n)
        rays = np.stack([x, y, z], axis=1)
        with np.errstate(invalid="ignore"):
            rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        rays[~ok] = np.nan
        return rays, ok

    def _radial(self, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Distorted radius of the radial part alone, ``r num(r^2)/den(r^2)``, and its slope."""
        k1, k2, _, _, k3, k4, k5, k6 = self._coeffs
        s = r * r
        num = 1.0 + s * (k1 + s * (k2 + s * k3))
        den = 1.0 + s * (k4 + s * (k5 + s * k6))
        dnum = k1 + s * (2.0 * k2 + s * 3.0 * k3)
        dden = k4 + s * (2.0 * k5 + s * 3.0 * k6)
        radial = num / den
        return r * radial, radial + 2.0 * s * (dnum * den - num * dden) / (den * den)

    def _undistort_rational(
        self, xd: FloatArray, yd: FloatArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        # Start from the inverse of the radial part alone (1D, safeguarded, so inside the
        # domain and on the right branch), then let 2D Newton add the tangential terms.
        r_d = np.hypot(xd, yd)
        r, _ = _solve_increasing(self._radial, r_d, math.sqrt(self._limit_sq))
        with np.errstate(all="ignore"):
            scale = np.where(r_d > 0, r / r_d, 1.0)
        x = xd * scale
        y = yd * scale
        done = np.zeros(xd.shape, dtype=bool)
        active = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        with np.errstate(all="ignore"):
            for _ in range(_NEWTON_MAX_ITER):
                if active.size == 0:
                    break
                xa, ya = x[active], y[active]
                fx_, fy_, j_xx, j_xy, j_yx, j_yy = self._rational(xa, ya)
                ex = fx_ - xd[active]
                ey = fy_ - yd[active]
                det = j_xx * j_yy - j_xy * j_yx
                dx = (j_yy * ex - j_xy * ey) / det
                dy = (j_xx * ey - j_yx * ex) / det
                finite = np.isfinite(dx) & np.isfinite(dy)
                dx[~finite] = 0.0
                dy[~finite] = 0.0
                # Backtrack steps that would leave the valid domain.
                for _ in range(_MAX_BACKTRACK):
                    out = (xa - dx) ** 2 + (ya - dy) ** 2 >= self._limit_sq
                    if not out.any():
                        break
                    dx[out] *= 0.5
                    dy[out] *= 0.5
                x[active] = xa - dx
                y[active] = ya - dy
                conv = finite & (np.hypot(dx, dy) < _NEWTON_TOL)
                done[active[conv]] = True
                active = active[finite & ~conv]
            fx_, fy_, j_xx, j_xy, j_yx, j_yy = self._rational(x, y)
            residual = np.hypot(fx_ - xd, fy_ - yd)
            # A root on the folded side (past the radial fold, or where the tangential terms
            # flip the Jacobian) is not the pixel's true ray; same domain as in project().
            ok = (
                done
                & (residual < _RESIDUAL_TOL)
                & (x * x + y * y < self._limit_sq)
                & (j_xx * j_yy - j_xy * j_yx > _MIN_SLOPE)
            )
        return x, y, ok

    def _theta_d(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Fisheye ``theta_d(theta)`` and its slope."""
        k1, k2, k3, k4 = self._coeffs
        t2 = theta * theta
        theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
        slope = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
        return theta_d, slope

    def _undistort_fisheye(
        self, xd: FloatArray, yd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
        theta_d = np.hypot(xd, yd)
        theta, done = _solve_increasing(self._theta_d, theta_d, math.sqrt(self._limit_sq))
        with np.errstate(all="ignore"):
            residual = np.abs(self._theta_d(theta)[0] - theta_d)
            ok = done & (residual < _RESIDUAL_TOL) & (theta * theta < self._limit_sq)
            sin_t = np.sin(theta)
            ux = np.where(theta_d > 0, xd / theta_d, 0.0)
            uy = np.where(theta_d > 0, yd / theta_d, 0.0)
        return sin_t * ux, sin_t * uy, np.cos(theta), ok


@dataclass(frozen=True, slots=True)
class DoubleSphereCamera:
    """Double sphere camera model, Usenko, Demmel, Cremers 2018, "The Double Sphere Camera
    Model" (3DV), Sec. 3.

    fx, fy, cx, cy: px; xi, alpha: the model's shape parameters (xi in [-1, 1], alpha in
    [0, 1]), as Kalibr's ``DOUBLESPHERE`` ``[fx, fy, cx, cy, xi, alpha]``.
    Projection (Eq. 40-42): ``d1 = |p|``, ``d2 = |(x, y, xi d1 + z)|``,
    ``u = fx x / (alpha d2 + (1 - alpha)(xi d1 + z)) + cx`` (v likewise), valid where
    ``z > -w2 d1`` (Eq. 43-45). Unprojection (Eq. 46-51): closed form, valid where
    ``r^2 <= 1 / (2 alpha - 1)`` for alpha > 0.5.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    xi: float
    alpha: float
    _w2: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)
        if not (math.isfinite(self.xi) and -1.0 <= self.xi <= 1.0):
            msg = f"double sphere xi must be in [-1, 1], got {self.xi}; check the calibration"
            raise CalibrationError(msg)
        if not (math.isfinite(self.alpha) and 0.0 <= self.alpha <= 1.0):
            msg = f"double sphere alpha must be in [0, 1], got {self.alpha}; check the calibration"
            raise CalibrationError(msg)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy", "xi", "alpha"):
            object.__setattr__(self, name, float(getattr(self, name)))
        a, xi = self.alpha, self.xi
        # Eq. 44-45.
        w1 = a / (1.0 - a) if a <= 0.5 else (1.0 - a) / a
        w2 = (w1 + xi) / math.sqrt(2.0 * w1 * xi + xi * xi + 1.0)
        object.__setattr__(self, "_w2", w2)

    @classmethod
    def from_intrinsics(
        cls, width: int, height: int, intrinsics: Sequence[float]
    ) -> DoubleSphereCamera:
        """From Kalibr's ``[fx, fy, cx, cy, xi, alpha]``."""
        if len(intrinsics) != 6:
            msg = (
                f"double sphere intrinsics are [fx, fy, cx, cy, xi, alpha], got "
                f"{len(intrinsics)} values: {list(intrinsics)}"
            )
            raise CalibrationError(msg)
        fx, fy, cx, cy, xi, alpha = (float(v) for v in intrinsics)
        return cls(width, height, fx, fy, cx, cy, xi, alpha)

    @property
    def K(self) -> FloatArray:
        """(3, 3) float64 ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (not a pinhole projection)."""
        return _K(self.fx, self.fy, self.cx, self.cy)

    def scaled(self, factor: float) -> DoubleSphereCamera:
        """The camera for the image resized by ``factor`` (see PinholeCamera.scaled)."""
        w, h, sx, sy = _scaled_size(self.width, self.height, factor)
        return DoubleSphereCamera(
            w,
            h,
            self.fx * sx,
            self.fy * sy,
            sx * (self.cx + 0.5) - 0.5,
            sy * (self.cy + 0.5) - 0.5,
            self.xi,
            self.alpha,
        )

    def project(self, points_cam: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Pixels of points in the optical frame, Usenko et al. 2018 Eq. 40-45.

        points_cam: (N, 3) float64, camera optical frame. Returns uv: (N, 2) float64 px (NaN
        outside the valid projection domain of Eq. 43) and valid: (N,) bool (domain and image).
        Points behind the camera can be valid: the model covers more than 180 deg.
        """
        p = _points(points_cam)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        a, xi = self.alpha, self.xi
        with np.errstate(divide="ignore", invalid="ignore"):
            d1 = np.sqrt(x * x + y * y + z * z)
            zs = xi * d1 + z
            d2 = np.sqrt(x * x + y * y + zs * zs)
            den = a * d2 + (1.0 - a) * zs
            uv = np.stack([self.fx * x / den + self.cx, self.fy * y / den + self.cy], axis=1)
        domain = (z > -self._w2 * d1) & (den > 0) & np.isfinite(uv).all(axis=1)
        uv[~domain] = np.nan
        return uv, domain & inside_image(uv, self.width, self.height)

    def unproject(self, uv: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Unit viewing rays of pixels, Usenko et al. 2018 Eq. 46-51 (closed form).

        uv: (N, 2) float64 px. Returns rays: (N, 3) unit float64, optical frame (NaN where not
        valid) and valid: (N,) bool: r^2 in the range of Eq. 51 and the ray inside the
        projection domain of Eq. 43, so that project(unproject(uv)) == uv.
        """
        q = _pixels(uv)
        a, xi = self.alpha, self.xi
        mx = (q[:, 0] - self.cx) / self.fx
        my = (q[:, 1] - self.cy) / self.fy
        r2 = mx * mx + my * my
        ok = np.isfinite(r2)
        if a > 0.5:
            ok &= r2 <= 1.0 / (2.0 * a - 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mz = (1.0 - a * a * r2) / (a * np.sqrt(1.0 - (2.0 * a - 1.0) * r2) + 1.0 - a)
            k = (mz * xi + np.sqrt(mz * mz + (1.0 - xi * xi) * r2)) / (mz * mz + r2)
            rays = np.stack([k * mx, k * my, k * mz - xi], axis=1)
            rays /= np.linalg.norm(rays, axis=1, keepdims=True)
            ok &= np.isfinite(rays).all(axis=1) & (rays[:, 2] > -self._w2)
        rays[~ok] = np.nan
        return rays, ok
