"""Import a glove's own recordings (CSV/TSV as loggers write them, C3D analog channels) into a
handbench session: :mod:`.tables` reads the files, :mod:`.detect` proposes a mapping,
:mod:`.mapping` is that mapping (saved as JSON), :mod:`.convert` writes the session.
``docs/bring-your-own-glove.md`` is the user's guide."""

from handbench.io.importer.convert import SourceRecording, discover, guess_kind, import_folder, read_sources, write_session
from handbench.io.importer.detect import Proposal, propose
from handbench.io.importer.mapping import ColumnMap, ImporterError, ImportIssue, Mapping, TimeSpec

__all__ = ["ColumnMap", "ImportIssue", "ImporterError", "Mapping", "Proposal", "SourceRecording", "TimeSpec", "discover",
           "guess_kind", "import_folder", "propose", "read_sources", "write_session"]
