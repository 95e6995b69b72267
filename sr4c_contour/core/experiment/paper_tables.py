"""The paper's Tables 3 and 4 as published, and which one a run is compared with."""

from dataclasses import dataclass
from typing import Any, Optional

from sr4c_contour.core.experiment.error_table import (ErrorRow, find_row, ROW_TRACKING_Y,
                                                      ROW_TRACKING_Z)

# The paper's tables have a single "Contour error" row; which of ours it corresponds to is not
# stated. Reports set it against the commanded-path row by default (see report.py).
PAPER_ROW_CONTOUR = 'Contour error'


@dataclass(frozen=True)
class PaperTable:
    """
    A table as published (Wang et al., Symmetry 2022, 14, 2533), values in um.

    :param key: short identifier ('table3_nurbs', 'table4_quintic').
    :param title: the paper's caption.
    :param path_kind: 'nurbs' or 'quintic': which of our paths it is compared with.
    :param rows: the published rows, named as in the paper.
    """

    key: str
    title: str
    path_kind: str
    rows: tuple[ErrorRow, ...]

    def row(self, name: str) -> ErrorRow:
        """
        Return the row called ``name``.

        :param name: 'Tracking error-Y', 'Tracking error-Z' or 'Contour error'.
        :return: the row.
        :raises KeyError: if the table has no such row.
        """
        return find_row(self.rows, name, f'PaperTable {self.key!r}')

    def to_dict(self) -> dict[str, Any]:
        """
        Return a JSON-ready dictionary.

        :return: the table as plain Python types.
        """
        return {'key': self.key, 'title': self.title, 'path_kind': self.path_kind,
                'rows': [{'name': r.name, 'max_um': r.max_um, 'rms_um': r.rms_um}
                         for r in self.rows]}


PAPER_TABLE_3_NURBS = PaperTable(
    key='table3_nurbs', title='Table 3. Error value of the NURBS curve.', path_kind='nurbs',
    rows=(ErrorRow(ROW_TRACKING_Y, 27.792, 4.721), ErrorRow(ROW_TRACKING_Z, 24.231, 3.134),
          ErrorRow(PAPER_ROW_CONTOUR, 9.922, 1.536)))
PAPER_TABLE_4_QUINTIC = PaperTable(
    key='table4_quintic', title='Table 4. Error value of the five-order polynomial curve.',
    path_kind='quintic',
    rows=(ErrorRow(ROW_TRACKING_Y, 142.72, 76.03), ErrorRow(ROW_TRACKING_Z, 117.13, 53.14),
          ErrorRow(PAPER_ROW_CONTOUR, 39.72, 24.06)))
PAPER_TABLES: tuple[PaperTable, ...] = (PAPER_TABLE_3_NURBS, PAPER_TABLE_4_QUINTIC)
PAPER_NOTE = (
    'Paper values: Wang et al., Symmetry 2022, 14, 2533, Tables 3 and 4. Its conclusions say the '
    'contour error RMS "decreases from 39.72 um to 9.922 um": those are the maxima; the RMS '
    'values of the tables are 24.06 um and 1.536 um. The paper does not say whether its contour '
    'error is measured to the commanded curve or to the exact lemniscate, nor its duration, '
    'time law, gains or plant non-idealities.')


def paper_table_for(path_name: str) -> Optional[PaperTable]:
    """
    Pick the published table to compare a run with, from its path name.

    A name containing 'nurbs' maps to Table 3; one containing 'quintic' or 'poly' to Table 4
    (case-insensitive, 'nurbs' first).

    :param path_name: the run's path name.
    :return: the table, or None if the name matches neither.
    """
    name = path_name.lower()
    if 'nurbs' in name:
        return PAPER_TABLE_3_NURBS
    if 'quintic' in name or 'poly' in name:
        return PAPER_TABLE_4_QUINTIC
    return None
