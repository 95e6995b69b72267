"""
Every refusal of the analysis: one root, :class:`AnalysisError`, under the package's Sr4cError.

The command-line tools (``analyze``, ``identify_friction``, ``reindex``) catch
:class:`~sr4c_contour.core.errors.Sr4cError` and turn it into one line and exit code 2; a bug in
numpy, rosbags or matplotlib stays a traceback. Each error is a :class:`ValueError` too, as
before.
"""

from sr4c_contour.core.errors import Sr4cError


class AnalysisError(Sr4cError):
    """A bag, a record or an option that the analysis refuses; the message names it."""


class BagError(AnalysisError):
    """A bag directory that is missing, unfinished, or not what the reader expects."""


class ReindexError(BagError):
    """A bag directory that cannot be rebuilt, with what was found in it."""


class BagRecordError(AnalysisError):
    """A bag that lacks what a run record needs, or holds it in a form that is not expected."""


class MessageConversionError(AnalysisError):
    """A message whose type or field the Jazzy typestore does not know."""


class AnalyzeInputError(AnalysisError):
    """Command-line input that cannot be analysed as a set of runs."""


class PlotError(AnalysisError):
    """Plot input is invalid (no records, wrongly shaped samples, missing series)."""


class ReportError(AnalysisError):
    """Report input is invalid (no tables, unknown row name)."""


class AnimationError(AnalysisError):
    """Animation options out of range, or an output format that is not supported."""


class ViewError(AnalysisError):
    """A companion bag that cannot be written (no truth samples, an unexpected directory)."""
