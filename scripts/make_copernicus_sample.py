"""Write ``riimpii/data/copernicus_sample.nc``: a small synthetic current in the layout of
a Copernicus Marine product.

The layout is that of a ``copernicusmarine subset`` of the global analysis and
forecast currents, ``cmems_mod_glo_phy-cur_anfc_0.083deg_PT6H-i``
(GLOBAL_ANALYSISFORECAST_PHY_001_024): NetCDF-4, dimensions ``time``, ``depth``,
``latitude``, ``longitude``; float32 ``uo`` and ``vo`` (``eastward_sea_water_velocity``,
``northward_sea_water_velocity``, m s-1) with NaN as ``_FillValue`` over land and below
the sea floor; float32 1/12° coordinates with their CF attributes, the model's first 23
depth levels (0.49–109.7 m, positive down) and 6-hourly times in seconds since 1970.

The values are made up, not a forecast: over the Iroise Sea (off Brest, 5.0–4.0 W,
48.0–48.6 N, 2024-05-01 for two days) a 0.15 m/s mean drift to the north-east plus an
M2 tidal ellipse (12.42 h, 0.6 m/s along its major axis, 0.2 m/s across), both decaying
with depth over 40 m; land in the north-east corner and a sea floor shoaling towards it.
Deterministic (no random draws): running it again writes the same numbers.

Run: ``python scripts/make_copernicus_sample.py [--out riimpii/data/copernicus_sample.nc]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

DEPTHS = (0.494025, 1.541375, 2.645669, 3.819495, 5.078224, 6.440614, 7.92956, 9.572997,
          11.405, 13.46714, 15.81007, 18.49556, 21.59882, 25.21141, 29.44473, 34.43415,
          40.34405, 47.37369, 55.76429, 65.80727, 77.85385, 92.32607, 109.7293)
"""The first 23 depth levels of the GLO12 model, metres."""
START = np.datetime64("2024-05-01T00:00:00")
FRAMES = 9  # 6-hourly over two days
M2_PERIOD = 12.4206 * 3600.0  # seconds
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "riimpii" / "data" / "copernicus_sample.nc"


def dataset():
    """The sample as an xarray Dataset, in the product's layout."""
    import xarray

    lon = np.round(np.arange(-5.0, -4.0 + 1e-9, 1.0 / 12.0), 6).astype(np.float32)
    lat = np.round(np.arange(48.0, 48.6 + 1e-9, 1.0 / 12.0), 6).astype(np.float32)
    depth = np.array(DEPTHS, dtype=np.float32)
    seconds = (START - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "s")
    time = seconds + 6 * 3600.0 * np.arange(FRAMES)
    t = (time - seconds)[:, None, None, None]
    z = depth.astype(float)[None, :, None, None]
    la, lo = np.meshgrid(lat.astype(float), lon.astype(float), indexing="ij")
    decay = np.exp(-z / 40.0)
    phase = 2.0 * np.pi * t / M2_PERIOD + 0.8 * (lo + 5.0)  # the tide's phase travels east
    major, minor = 0.6 * np.cos(phase), 0.2 * np.sin(phase)
    angle = np.radians(60.0)  # major axis 60° from east
    u = decay * (0.1 + major * np.cos(angle) - minor * np.sin(angle))
    v = decay * (0.11 + major * np.sin(angle) + minor * np.cos(angle))
    land = (lo > -4.3) & (la > 48.38)
    floor = 40.0 + 160.0 * np.hypot((lo + 4.0) / 1.0, (la - 48.6) / 0.6) / np.sqrt(2.0)
    missing = land[None, None] | (z > floor[None, None])
    u = np.where(missing, np.nan, u).astype(np.float32)
    v = np.where(missing, np.nan, v).astype(np.float32)
    dims = ("time", "depth", "latitude", "longitude")
    speed = {"units": "m s-1", "unit_long": "Meters per second", "valid_min": np.float32(-5.0),
             "valid_max": np.float32(5.0)}
    data = xarray.Dataset(
        {
            "uo": (dims, u, {"standard_name": "eastward_sea_water_velocity",
                             "long_name": "Eastward velocity", **speed}),
            "vo": (dims, v, {"standard_name": "northward_sea_water_velocity",
                             "long_name": "Northward velocity", **speed}),
        },
        coords={
            "time": ("time", time, {"standard_name": "time", "long_name": "Time", "axis": "T",
                                    "units": "seconds since 1970-01-01 00:00:00",
                                    "calendar": "gregorian", "unit_long": "Seconds Since 1970-01-01"}),
            "depth": ("depth", depth, {"standard_name": "depth", "long_name": "Depth", "axis": "Z",
                                       "units": "m", "positive": "down", "unit_long": "Meters"}),
            "latitude": ("latitude", lat, {"standard_name": "latitude", "long_name": "Latitude",
                                           "axis": "Y", "units": "degrees_north",
                                           "unit_long": "Degrees North"}),
            "longitude": ("longitude", lon, {"standard_name": "longitude", "long_name": "Longitude",
                                             "axis": "X", "units": "degrees_east",
                                             "unit_long": "Degrees East"}),
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": "Synthetic sample in the layout of cmems_mod_glo_phy-cur_anfc_0.083deg_PT6H-i",
            "institution": "riimpii (synthetic values, not Copernicus Marine data)",
            "source": "scripts/make_copernicus_sample.py",
            "comment": "Made-up currents for tests and tutorials; the real product is fetched "
                       "with the copernicusmarine tool.",
        },
    )
    for name in ("uo", "vo"):
        data[name].encoding.update({"_FillValue": np.float32(np.nan), "dtype": "float32"})
    for name in ("depth", "latitude", "longitude"):
        data[name].encoding.update({"_FillValue": None, "dtype": "float32"})
    data["time"].encoding.update({"_FillValue": None, "dtype": "float64"})
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="NetCDF file to write")
    args = parser.parse_args()
    dataset().to_netcdf(args.out, engine="h5netcdf")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
