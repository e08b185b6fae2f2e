"""Real glider data: readers, cleaning, windows and the corpus the scenarios draw from."""

from rlpomcp.data.clean import CleaningReport, clean_table
from rlpomcp.data.readers import Trajectory, read_erddap_csv, read_netcdf4, read_seaglider_nc, read_trajectory
from rlpomcp.data.windows import Window, WindowConfig, cut_windows

__all__ = [
    "CleaningReport",
    "Trajectory",
    "Window",
    "WindowConfig",
    "clean_table",
    "cut_windows",
    "read_erddap_csv",
    "read_netcdf4",
    "read_seaglider_nc",
    "read_trajectory",
]
