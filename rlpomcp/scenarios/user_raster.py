"""A bay-camera world from the user's own raster: ``--world PATH --mask 'land:>0'``.

Readers, by content: ``.npy``, netCDF grids (the first 2-D numeric variable, via xarray) and GeoTIFF (via
rasterio, when installed); the raster is taken north-up. ``--mask``: ``land:<op><number>`` masks the pixels
where the comparison holds, ``water:<op><number>`` keeps only those (``op``: ``>, >=, <, <=, ==``); NaN
pixels are always masked, and only the largest 4-connected free component is kept. The field is the value
rescaled to [0, 1] over the free pixels (``info["value_range"]``). Poses every ``stride`` pixels (about
:data:`TARGET_POSES` along the long side), a ``stride`` x ``stride`` footprint read as at most
:data:`CAMERA_POINTS` x :data:`CAMERA_POINTS` points, the camera kernel of :mod:`.bay`, and a start pose
drawn from the seed. Why the camera is capped: docs/design/scenarios.md ("User rasters")."""

from __future__ import annotations

import operator
import re
from pathlib import Path

import numpy as np

from rlpomcp.errors import DataError, UsageError
from rlpomcp.world.base import World
from rlpomcp.world.raster import pose_mask, raster_to_xy, raster_world

_RULE = re.compile(r"^\s*(land|water)\s*:\s*(>=|<=|==|>|<)\s*([-+0-9.eE]+)\s*$")
_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le, "==": operator.eq}
#: Poses along the raster's long side when no stride is given.
TARGET_POSES = 30
#: The camera's points per footprint side at most (the shipped ``bay-camera:srtm`` camera's 5 x 5).
CAMERA_POINTS = 5


def load_raster(path: str | Path) -> np.ndarray:
    """The 2-D float raster of ``path`` (north-up rows). Shapes: returns ``(rows, cols)``."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"--world {path}: no such file; give a .npy, GeoTIFF or netCDF grid")
    with path.open("rb") as f:
        head = f.read(8)
    if head[:6] == b"\x93NUMPY":
        try:
            grid = np.load(path, allow_pickle=False)
        except ValueError as exc:
            raise DataError(f"{path}: unreadable .npy ({exc})") from exc
    elif head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        grid = _geotiff(path)
    elif head[:3] == b"CDF" or head == b"\x89HDF\r\n\x1a\n":
        grid = _netcdf_grid(path)
    else:
        raise UsageError(f"--world {path}: not a .npy, GeoTIFF or netCDF file")
    grid = real_values(np.asarray(grid), path)
    grid = np.squeeze(grid)
    if grid.ndim != 2 or min(grid.shape) < 4:
        raise DataError(f"{path}: want a 2-D raster of at least 4 x 4 pixels, got shape {grid.shape}")
    return grid


#: dtype kinds of a raster of field values: signed and unsigned integers, floats.
REAL_KINDS = "iuf"


def real_values(grid: np.ndarray, path: Path) -> np.ndarray:
    """``grid`` as float64 if it holds real numbers; a one-line DataError for anything else (strings,
    booleans, dates, records, and complex numbers, whose imaginary part a cast would silently drop)."""
    kind = grid.dtype.kind
    if kind == "c":
        raise DataError(
            f"{path}: complex values (dtype {grid.dtype}); save the real field you want to survey, "
            "e.g. np.abs(a) or a.real, as a float array"
        )
    if kind not in REAL_KINDS:
        raise DataError(
            f"{path}: dtype {grid.dtype} is not a raster of numbers; save the field as a float or "
            "integer array"
        )
    return grid.astype(np.float64)


def _geotiff(path: Path) -> np.ndarray:
    try:
        import rasterio
    except ImportError:
        raise UsageError(
            f"--world {path}: reading GeoTIFF needs rasterio (pip install rasterio); "
            "or save the raster as .npy"
        ) from None
    with rasterio.open(path) as src:
        band = src.read(1, masked=True)
    values = real_values(np.ma.getdata(band), path)
    return np.where(np.ma.getmaskarray(band), np.nan, values)


def _netcdf_grid(path: Path) -> np.ndarray:
    import xarray as xr

    try:
        ds = xr.open_dataset(path, engine="h5netcdf" if path.read_bytes()[:1] == b"\x89" else "scipy")
    except Exception as exc:  # noqa: BLE001 - any parser failure is a bad file
        raise DataError(f"{path}: unreadable netCDF ({type(exc).__name__}: {exc})") from exc
    with ds:
        for name, var in ds.data_vars.items():
            if var.squeeze().ndim == 2 and var.dtype.kind in REAL_KINDS:
                grid = var.squeeze()
                lat = next((d for d in grid.dims if d.lower().startswith("lat") or d.lower() == "y"), None)
                values = np.asarray(grid.values, dtype=np.float64)
                if lat is not None and grid.dims.index(lat) == 0:
                    coords = np.asarray(grid[lat].values, dtype=np.float64)
                    if len(coords) > 1 and coords[0] < coords[-1]:
                        values = values[::-1]
                return values
            del name
    raise DataError(f"{path}: no 2-D numeric variable in the netCDF file")


def parse_mask(rule: str) -> tuple[str, str, float]:
    """``land:>0`` -> ``("land", ">", 0.0)``; UsageError showing the form otherwise."""
    m = _RULE.match(rule or "")
    if not m:
        raise UsageError(
            f"--mask {rule!r}: want land:<op><number> or water:<op><number>, op one of "
            f"{', '.join(_OPS)} (e.g. 'land:>0')"
        )
    return m.group(1), m.group(2), float(m.group(3))


def free_pixels(grid: np.ndarray, rule: str) -> np.ndarray:
    """Pixels a pose may sit over under ``rule``. Shapes: ``(rows, cols) -> (rows, cols)`` bool."""
    kind, op, value = parse_mask(rule)
    finite = np.isfinite(grid)
    hit = np.zeros(grid.shape, dtype=bool)
    hit[finite] = _OPS[op](grid[finite], value)
    return finite & (~hit if kind == "land" else hit)


def build_user_raster_world(path: str | Path, mask: str, seed: int, stride: int | None = None) -> World:
    """A camera world over the user's raster ``path`` with ``mask`` (module docstring)."""
    from rlpomcp.scenarios.bay import PIXEL_SIZE_M, belief_kernel

    grid = load_raster(path)
    free = free_pixels(grid, mask)
    if not free.any():
        raise DataError(
            f"{path}: --mask {mask!r} leaves no free pixel; check the rule against the values "
            f"({np.nanmin(grid):.4g}..{np.nanmax(grid):.4g})"
        )
    lo, hi = float(grid[free].min()), float(grid[free].max())
    if hi <= lo:
        raise DataError(f"{path}: the free pixels are all {lo:.4g}; nothing to survey")
    field = np.where(free, (np.nan_to_num(grid, nan=lo) - lo) / (hi - lo), 0.0).clip(0.0, 1.0)
    stride = stride or max(1, int(np.ceil(max(grid.shape) / TARGET_POSES)))
    water_xy, field_xy = raster_to_xy(free), raster_to_xy(field)
    poses = pose_mask(water_xy, stride)
    if poses.sum() < 2:
        raise DataError(f"{path}: fewer than 2 free poses at a stride of {stride} px; use a larger raster")
    idx = np.argwhere(poses)
    start = idx[np.random.default_rng([int(seed), 0xBA2]).integers(len(idx))] * stride * PIXEL_SIZE_M
    kernel = belief_kernel(field_xy, stride, 2.0)
    camera = min(stride, CAMERA_POINTS)
    info = {
        "scenario": "bay-camera", "variant": "user-raster", "split": "user", "source": str(path),
        "mask_rule": mask, "value_range": (lo, hi), "units": "raster value rescaled to [0, 1]",
        "kernel_lengthscale_m": float(kernel.scales(2)[0]),
        "kernel_noise_var": kernel.noise_var, "window_id": f"raster/{Path(path).name}",
        "camera_points": camera, "camera_spacing_px": stride / camera,
    }  # fmt: skip
    name = f"bay-camera/user/{Path(path).stem}/s{seed}"
    return raster_world(name, field_xy, water_xy, stride, start, PIXEL_SIZE_M, info, kernel, camera)
