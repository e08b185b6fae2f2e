"""Bay-Camera: a fixed-height drone with a camera over a raster of a water body, non-water masked.

The paper's hyper-spectral orthomosaics of a bay were not released; two real rasters stand in for them
(the field, lattice and camera: :mod:`rlpomcp.world.raster`). ``topobathy``: matplotlib's
``topobathy.npz`` (the Salish Sea), water where the value is at or below 0 m, one world with poses every 3
pixels and a 3 x 3 footprint. ``srtm``: the shipped SRTM tile ``N17E073`` (the Konkan coast of India), a
150 x 150 window flooded to its median grey level, poses every 5 pixels, a 5 x 5 footprint; training
windows in the tile's southern half, held-out ones in the northern. The field is the water depth rescaled
to [0, 1] (0 on land), on the largest 4-connected water component; a nominal 1 m per pixel. The seed picks
the start pose (and the ``srtm`` window; with ``variant=None`` the variant). The rasters, the kernel and
the choices: docs/design/scenarios.md ("Bay-Camera")."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy import ndimage

from rlpomcp.belief.gp import SEKernel
from rlpomcp.errors import DataError
from rlpomcp.world.base import World
from rlpomcp.world.raster import pose_mask, raster_to_xy, raster_world

VARIANTS = ("srtm", "topobathy")
#: Nominal metres per pixel (a drone's ground sample distance).
PIXEL_SIZE_M = 1.0
#: SRTM window side in pixels, pose stride in pixels, flood quantile of the window's grey levels.
SRTM_WINDOW_PX = 150
SRTM_STRIDE_PX = 5
SRTM_FLOOD_QUANTILE = 0.5
#: West edges (x, pixels from the tile's west edge) of the SRTM windows: east of the flat sea.
SRTM_WINDOW_X0 = (100, 125, 150, 175, 200)
#: South edges (y, pixels from the tile's south edge) per split; train and test rows never overlap.
SRTM_WINDOW_Y0 = {"train": (0, 15, 30), "test": (180, 195, 210)}
TOPOBATHY_STRIDE_PX = 3
#: Belief lengthscale in pose spacings: the SRTM valleys are a few pixels wide, the straits are broad.
KERNEL_LENGTHSCALE_POSES = {"srtm": 1.0, "topobathy": 4.0}
_SPLIT_ID = {"train": 0, "test": 1}


@lru_cache(maxsize=1)
def load_srtm() -> np.ndarray:
    """The shipped SRTM tile in ``(x, y)`` order (east, north). Shape ``(360, 360)``."""
    from importlib.resources import files

    path = files("rlpomcp") / "assets" / "raster" / "N17E073.npy"
    with path.open("rb") as fh:
        tile = np.load(fh)
    if tile.ndim != 2 or not np.all(np.isfinite(tile)):
        raise DataError(f"{path}: expected a finite 2-D raster, got shape {tile.shape}")
    return raster_to_xy(tile)


@lru_cache(maxsize=1)
def load_topobathy() -> np.ndarray:
    """matplotlib's topography/bathymetry sample in metres, ``(x, y)`` order. Shape ``(120, 91)``.

    Its rows run south to north (latitude ascends), unlike a north-up image.
    """
    from matplotlib import cbook

    with cbook.get_sample_data("topobathy.npz") as data:
        topo = np.asarray(data["topo"], dtype=np.float64)
        latitude = np.asarray(data["latitude"])
    if latitude[0] < latitude[-1]:
        topo = topo[::-1]
    return raster_to_xy(topo)


def depth_field(level: float, heights: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Water below ``level``: the mask, the depth rescaled to [0, 1] (0 on land), the deepest depth.

    Shapes: ``heights`` ``(nx, ny)`` -> ``(nx, ny)`` bool, ``(nx, ny)`` float, scalar.
    """
    water = heights <= level
    depth = np.clip(level - heights, 0.0, None)
    deepest = float(depth[water].max()) if water.any() else 0.0
    if deepest <= 0.0:
        raise DataError(f"no water below level {level:g}: the raster has no depth to survey")
    return water, depth / deepest, deepest


def srtm_windows(split: str) -> list[tuple[int, int]]:
    """The ``(x0, y0)`` south-west corners of the SRTM windows of a split."""
    return [(x0, y0) for y0 in SRTM_WINDOW_Y0[split] for x0 in SRTM_WINDOW_X0]


def _start_point(world_free: np.ndarray, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Metric position of a uniformly drawn free pose. Shapes: ``(nx, ny)`` bool -> ``(2,)``."""
    idx = np.argwhere(world_free)
    return idx[rng.integers(len(idx))] * spacing


def _build_srtm(seed: int, split: str, rng: np.random.Generator) -> World:
    tile = load_srtm()
    windows = srtm_windows(split)
    x0, y0 = windows[int(rng.integers(len(windows)))]
    grey = tile[x0 : x0 + SRTM_WINDOW_PX, y0 : y0 + SRTM_WINDOW_PX]
    level = float(np.quantile(grey, SRTM_FLOOD_QUANTILE))
    water, field, deepest = depth_field(level, grey)
    info = {
        "variant": "srtm",
        "source": "rlpomcp/assets/raster/N17E073.npy (SRTM grey levels)",
        "window_px": f"x{x0}-{x0 + SRTM_WINDOW_PX},y{y0}-{y0 + SRTM_WINDOW_PX}",
        "water_rule": f"grey level <= {level:.2f}, the window's {SRTM_FLOOD_QUANTILE:g} quantile",
        "flood_level": level,
        "max_depth_grey": deepest,
    }
    name = f"bay-camera/srtm/x{x0}y{y0}/s{seed}"
    return _finish(name, "srtm", field, water, SRTM_STRIDE_PX, split, rng, info)


def _build_topobathy(seed: int, split: str, rng: np.random.Generator) -> World:
    water, field, deepest = depth_field(0.0, load_topobathy())
    info = {
        "variant": "topobathy",
        "source": "matplotlib.cbook.get_sample_data('topobathy.npz')",
        "water_rule": "value <= 0 m (land, value > 0, is masked)",
        "max_depth_m": deepest,
    }
    name = f"bay-camera/topobathy/s{seed}"
    return _finish(name, "topobathy", field, water, TOPOBATHY_STRIDE_PX, split, rng, info)


def belief_kernel(field: np.ndarray, stride: int, lengthscale_poses: float) -> SEKernel:
    """The belief's SE kernel for a camera world (see the module docstring).

    Shapes: ``field`` ``(nx, ny)``.
    """
    rough = field - ndimage.uniform_filter(field, size=stride, mode="nearest")
    return SEKernel(
        signal_var=1.0 / 12.0,
        lengthscale=lengthscale_poses * stride * PIXEL_SIZE_M,
        noise_var=max(float(np.var(rough)), 1e-4),
    )


def _finish(
    name: str,
    variant: str,
    field: np.ndarray,
    water: np.ndarray,
    stride: int,
    split: str,
    rng: np.random.Generator,
    info: dict,
) -> World:
    start = _start_point(pose_mask(water, stride), stride * PIXEL_SIZE_M, rng)
    kernel = belief_kernel(field, stride, KERNEL_LENGTHSCALE_POSES[variant])
    info = {
        "scenario": "bay-camera",
        "split": split,
        "units": "relative water depth (0 shore, 1 deepest)",
        "kernel_lengthscale_m": float(kernel.scales(2)[0]),
        "kernel_noise_var": kernel.noise_var,
        **info,
    }
    return raster_world(name, field, water, stride, start, PIXEL_SIZE_M, info, kernel)


def build_bay_camera(variant: str | None, seed: int, split: str) -> World:
    """Build one Bay-Camera world (see the module docstring for the rules). Same arguments, same world."""
    rng = np.random.default_rng([int(seed), _SPLIT_ID[split], 0xBA1])
    if variant is None:
        variant = VARIANTS[int(rng.integers(len(VARIANTS)))]
    if variant == "srtm":
        return _build_srtm(seed, split, rng)
    if variant == "topobathy":
        return _build_topobathy(seed, split, rng)
    raise ValueError(f"bay-camera has no variant {variant!r}; variants: {', '.join(VARIANTS)}")
