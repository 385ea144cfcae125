"""`Run`: one run at one version, as xarray and pandas objects.

Like xarray's `open_dataset`, nothing large is read when a run is opened or its series and
space-time field are made: their data are Dask arrays over the archive's Zarr arrays, read when
used (``.values``, ``.load()``, a plot). Only the time and position coordinates are read (one
float per frame or per pixel column). The arrays keep the archive's units and long names;
the summary, quality and provenance come along as attributes.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Any

from ..archive import layout
from ..errors import InputError, NotFoundError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import xarray as xr

    from ..archive.repo import View

__all__ = ["Run"]

#: summary values copied onto the series' attributes (scalars only; the whole summary is `Run.summary`)
_SERIES_ATTRS = ("F_in_cm2_s", "X_c_cm", "X_c_min_cm", "t_c_s", "theta_s_deg", "h_cm", "h0_cm", "regime",
                 "t0_video_s", "t_outlet_s", "n_avalanches")


def _lazy(arr, name: str):
    """A Dask array reading the Zarr array `arr` chunk by chunk when computed (named, so that making
    it reads nothing: dask would otherwise hash the array's values for a name)."""
    import dask.array as da
    import numpy as np

    meta = np.empty((0,) * arr.ndim, dtype=arr.dtype)  # given, so that dask reads no slice to find it
    return da.from_array(arr, chunks=arr.chunks, name=name, inline_array=True, asarray=False, meta=meta)


def _attrs(arr, defaults: tuple[str, str] | None) -> dict:
    a = {k: v for k, v in dict(arr.attrs).items() if k != "_FillValue"}
    if defaults is not None:
        a.setdefault("units", defaults[0])
        a.setdefault("long_name", defaults[1])
    return a


class Run:
    """One run of an archive version: :attr:`summary`, :meth:`series`, :meth:`spacetime`,
    :meth:`events`. Made by :meth:`heaparchive.Archive.run`."""

    def __init__(self, view: "View", run_id: str):
        self._view = view
        self.run_id = run_id
        self._group = layout.run_group(view.root, run_id)  # NotFoundError: "no run ... in the archive"

    def __repr__(self) -> str:
        return f"<heaparchive.Run {self.run_id!r} at {self._view.snapshot}>"

    @property
    def snapshot(self) -> str:
        """The snapshot the run is read at."""
        return self._view.snapshot

    @cached_property
    def summary(self) -> dict:
        """The ``show --json`` document: metadata, values with their stderrs, quality, calibration,
        provenance (CONTRACT.md)."""
        from ..archive.query import show_run

        return show_run(self._view, self.run_id)

    @property
    def processed(self) -> bool:
        """Whether the run has products at this version."""
        return "products" in self._group and "series" in self._group["products"]

    @property
    def quality(self) -> dict:
        """The self-checks: ``{"status": "ok" | "suspect" | None, "flags": [...], "notes": [...]}``."""
        return self.summary.get("quality") or {"status": None, "flags": [], "notes": []}

    def _products(self, part: str):
        if not self.processed:
            raise NotFoundError(f"run {self.run_id!r} has not been processed yet (heaparchive process {self.run_id})")
        p = self._group["products"]
        if part not in p:
            raise NotFoundError(f"run {self.run_id!r} has no products/{part} (processed with "
                                f"products.{'surface' if part == 'measure' else part} off; heaparchive process "
                                f"{self.run_id} --force with a pipeline that keeps it)")
        return p[part]

    def _name(self, part: str, var: str) -> str:
        return f"heaparchive-{self.snapshot}-{self.run_id}-{part}-{var}"

    def series(self) -> "xr.Dataset":
        """The per-frame series over ``t`` (s since the first grains touched the floor): area, X, theta,
        apex, h..., with units and long names; lazy (Dask). Attributes: the summary's values, the
        quality status, the run id and snapshot."""
        import numpy as np
        import xarray as xr

        from ..definitions import SERIES_VARS

        g = self._products("series")
        t = g["t"]
        data = {k: (("t",), _lazy(g[k], self._name("series", k)), _attrs(g[k], SERIES_VARS.get(k)))
                for k in sorted(g.array_keys()) if k != "t"}
        summ = self.summary
        attrs = {k: summ[k] for k in _SERIES_ATTRS if summ.get(k) is not None}
        attrs.update(run_id=self.run_id, snapshot=self.snapshot, quality=self.quality.get("status") or "unknown")
        return xr.Dataset(data, coords={"t": ("t", np.asarray(t[...]), _attrs(t, SERIES_VARS["t"]))}, attrs=attrs)

    def spacetime(self, name: str = "surface") -> "xr.DataArray":
        """A space-time field over (``t``, position), lazy (Dask): ``"surface"`` (t, x) the free-surface
        height above the floor in cm, or ``"wall_line"`` (t, y) the grey level beside the closed wall.
        ``t`` is in s since the first grains touched the floor, as in :meth:`series`."""
        import numpy as np
        import xarray as xr

        from ..definitions import MEASURE_VARS

        other = {"surface": "x", "wall_line": "y"}.get(name)
        if other is None:
            raise InputError(f"spacetime: name must be 'surface' or 'wall_line', got {name!r}")
        m = self._products("measure")
        if name not in m or other not in m:
            raise NotFoundError(f"run {self.run_id!r} has no {name} field (processed with products.{name} off)")
        t0 = self.summary.get("t0_video_s") or 0.0
        t = np.asarray(m["t_video_s"][...]) - t0
        coords = {"t": ("t", t, {"units": "s", "long_name": MEASURE_VARS["t_video_s"][2] + " minus t0_video_s"}),
                  other: (other, np.asarray(m[other][...]), _attrs(m[other], MEASURE_VARS[other][1:]))}
        attrs = _attrs(m[name], MEASURE_VARS[name][1:])
        attrs.update(run_id=self.run_id, snapshot=self.snapshot)
        return xr.DataArray(_lazy(m[name], self._name("measure", name)), dims=("t", other), coords=coords,
                            name=name, attrs=attrs)

    def events(self) -> "pd.DataFrame":
        """The avalanche / front catalog of the intermittent regime (``events --json``), one row per
        avalanche in time order; units in ``df.attrs["units"]`` (docs/definitions.md)."""
        from ._frames import events_frame

        if not self.processed:
            raise NotFoundError(f"run {self.run_id!r} has not been processed yet (heaparchive process {self.run_id})")
        cols = layout.read_events(self._group)
        if cols is None:
            raise NotFoundError(f"run {self.run_id!r} has no event catalog: it was processed before the catalog "
                                f"existed (heaparchive process {self.run_id})")
        return events_frame(cols, run_id=self.run_id, snapshot=self.snapshot)
