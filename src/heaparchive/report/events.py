"""The hook for a run's event catalog (avalanches and fronts of the intermittent regime).

`run_events` reads the catalog through `query.run_events(view, run_id)`, the
library call behind `heaparchive events` (CONTRACT.md, `events --json`); a run
processed before the catalog existed has none, and its page says so ("no event
catalog for this run").
"""

from __future__ import annotations

from typing import Any

from ..errors import NotFoundError

#: the columns of the event table, in the order of `events --json` (CONTRACT.md)
EVENT_COLUMNS = (("t_s", "t", "s"), ("plateau_start_s", "plateau start", "s"), ("plateau_s", "plateau", "s"),
                 ("plateau_mass_s", "plateau mass", "s"), ("dX_cm", "ΔX", "cm"),
                 ("theta_before_deg", "θ before", "deg"), ("theta_after_deg", "θ after", "deg"),
                 ("front_speed_cm_s", "front speed", "cm/s"), ("avalanche_s", "avalanche", "s"),
                 ("avalanche_speed_cm_s", "avalanche speed", "cm/s"), ("partial", "partial", None))


def run_events(view, run_id: str) -> list[dict[str, Any]] | None:
    """The run's events in time order, or None when there is no event catalog for it."""
    from ..archive import query

    try:
        doc = query.run_events(view, run_id)
    except NotFoundError:
        return None
    events = doc.get("events") if isinstance(doc, dict) else doc
    return None if events is None else list(events)
