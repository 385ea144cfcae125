"""Ingest: a run's inputs validated and stored in one commit (`run`), and the
runs of a folder found by file stem and ingested one commit each (`batch`)."""

from .batch import Candidate, find_runs, ingest_folder
from .run import IngestPlan, IngestResult, commit_plan, ingest, plan_ingest

__all__ = ["Candidate", "IngestPlan", "IngestResult", "commit_plan", "find_runs", "ingest", "ingest_folder",
           "plan_ingest"]
