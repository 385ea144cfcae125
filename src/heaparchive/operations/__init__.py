"""The operations that change the archive, each one commit under the archive's lock
(`Archive.write`): nothing is half-written, a failed operation leaves the archive as it was.

Modules: `ingest` (one run, or a folder of runs one commit each), `amend` (a run's metadata or
rig log replaced), `reprocess` (the scheduled job: every stale run brought up to date, one
reprocess at a time per archive), `versions` (tag a snapshot, collect garbage). Processing
itself is :func:`heaparchive.pipeline.process.process` (its commit is `commit_products`).
The public face of these is :class:`heaparchive.Archive` (``ha.open_archive(path, mode="w")``).
"""
