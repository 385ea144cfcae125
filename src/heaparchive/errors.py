"""One exception tree for the whole package.

Every error a user can cause is a `HeapArchiveError`; each also subclasses the
matching built-in so callers that catch `ValueError` etc. keep working. The CLI
prints `str(err)` as one line and exits 1.
"""


class HeapArchiveError(Exception):
    """Base of every error heaparchive raises on purpose."""


class InputError(HeapArchiveError, ValueError):
    """A refused input: video, metadata, rig log, pipeline spec, option value."""


class VideoError(InputError):
    """A video (or frame folder) that cannot be read, or is truncated/empty."""


class MetadataError(InputError):
    """Run metadata that fails the schema or a physical sanity check."""


class RigLogError(InputError):
    """A rig log with missing columns, bad numbers or decreasing time."""


class SpecError(InputError):
    """A pipeline spec that is not valid TOML or not a valid pipeline."""


class NotFoundError(HeapArchiveError, LookupError):
    """A run, ref (tag/branch/snapshot) or archive that does not exist."""

    def __str__(self) -> str:  # LookupError subclasses would repr() the message
        return str(self.args[0]) if self.args else ""


class ArchiveError(HeapArchiveError, RuntimeError):
    """The archive cannot be opened, locked or committed."""


class AnalysisError(HeapArchiveError, ArithmeticError):
    """Degenerate data for a fit or prediction (too few runs, zero flux...)."""


class ReadOnlyError(ArchiveError):
    """A write asked of an archive opened read-only (`heaparchive.open_archive(path, mode="w")` writes)."""


class OutOfSpaceError(ArchiveError):
    """The disk (or quota) filled while writing: what was being written and how much room it needed."""


class DamagedError(ArchiveError):
    """Stored data that fails its own check (a sha256, a chunk that does not decode): `heaparchive check`."""
