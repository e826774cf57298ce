"""The calibration layer's errors (members of the :class:`~rtrkit.model.errors.RtrError`
family): a measurement file that is malformed, and a fit that cannot be done."""

from __future__ import annotations

from rtrkit.model.errors import RobotFileError, RtrError


class MeasurementFileError(RobotFileError):
    """A measurement folder's file is malformed. The message names the file, the row (the
    line of a CSV file, or of ``experiments.yaml``) and the field (a CSV column, or the
    dotted path of a YAML key), so the command line prints it as one line."""

    def __init__(
        self,
        message: str,
        *,
        source: str,
        row: int | None = None,
        field: str | None = None,
    ):
        self.row = row
        where = f"row {row}" if row is not None else ""
        if field:
            where = f"{where}, field {field}" if where else f"field {field}"
        super().__init__(message, source=source, field=where or None)
        self.field = field


class CalibrationError(RtrError):
    """The fit cannot be done (no training experiment, an unknown parameter, a statics
    solve that fails at the trial parameters, unidentifiable parameters)."""
