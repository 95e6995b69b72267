"""Tests of analysis.report (text tables, JSON) and analysis.plots (PNGs, geometry helpers)."""

import json
import math
import struct

from matplotlib import image as mpl_image
from matplotlib import pyplot
import numpy as np
import pytest

from sr4c_contour.analysis.plots import (
    auto_exaggeration, find_self_crossing, path_normal_deviation, plot_contour_comparison,
    plot_paths, plot_tracking_errors, PlotError)
from sr4c_contour.analysis.report import (
    format_comparison, format_paper_table, ReportError, results_to_json, tables_from_json,
    write_json)
from sr4c_contour.core.experiment.error_table import (
    compute_error_table, ErrorRow, ErrorTable, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_ESTIMATE,
    ROW_CONTOUR_EXACT, ROW_ESTIMATE_ERROR, ROW_TRACKING_Y, ROW_TRACKING_Z)
from sr4c_contour.core.experiment.paper_tables import (
    PAPER_NOTE, PAPER_TABLE_3_NURBS, PAPER_TABLE_4_QUINTIC)
from sr4c_contour.core.experiment.run_record import RunRecord

CENTRE_M = np.array([0.42, 0.0, 0.715])
LEMNISCATE_A_M = 0.1
# Largest curvature of this lemniscate (PAPER-NOTES: 0.034 /mm), rounded up.
KAPPA_MAX_PER_M = 35.0


def _lemniscate(s: np.ndarray) -> np.ndarray:
    """
    Return the rational parametrisation of Bernoulli's lemniscate in the Y-Z plane.

    :param s: angle parameter in rad; the double point is at s = pi/2 and 3 pi/2.
    :return: (K, 3) points in m.
    """
    d = 1.0 + np.sin(s) ** 2
    return CENTRE_M + np.column_stack((np.zeros(s.size), LEMNISCATE_A_M * np.cos(s) / d,
                                       LEMNISCATE_A_M * np.sin(s) * np.cos(s) / d))


def _table(label: str, path_name: str, scale: float) -> ErrorTable:
    """
    Build an ErrorTable with round values proportional to ``scale``.

    :param label: run label.
    :param path_name: path name (selects the paper table).
    :param scale: multiplier of the values.
    :return: the table.
    """
    names = (ROW_TRACKING_Y, ROW_TRACKING_Z, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_EXACT,
             ROW_CONTOUR_ESTIMATE, ROW_ESTIMATE_ERROR)
    rows = tuple(ErrorRow(name, scale * (k + 1), scale * (k + 1) / 4.0)
                 for k, name in enumerate(names))
    return ErrorTable(label=label, path_name=path_name, controller_name='ccc_local',
                      plant_name='ideal', rows=rows, t_from_s=0.5, t_start_s=0.5,
                      t_end_s=10.0, n_samples=9501)


def test_format_paper_table_reproduces_the_published_tables():
    """The published tables print with the paper's numbers, as printed in the paper."""
    text = format_paper_table(PAPER_TABLE_3_NURBS, PAPER_TABLE_3_NURBS.title)
    assert text.splitlines()[0] == 'Table 3. Error value of the NURBS curve.'
    assert 'max(|e|)/um' in text and '|e|_rms/um' in text
    for number in ('27.792', '4.721', '24.231', '3.134', '9.922', '1.536'):
        assert number in text
    text = format_paper_table(PAPER_TABLE_4_QUINTIC, 'Table 4')
    for number in ('142.72', '76.03', '117.13', '53.14', '39.72', '24.06'):
        assert number in text


def test_format_paper_table_of_our_table_lists_rows_and_window():
    """Our table has every row with its values and states the window and the run."""
    text = format_paper_table(_table('run_a', 'nurbs', 1.5), 'Our Table 3')
    lines = text.splitlines()
    row_y = next(line for line in lines if line.startswith(ROW_TRACKING_Y))
    assert row_y.split()[-2:] == ['1.5', '0.375']
    row_estimate = next(line for line in lines if line.startswith(ROW_ESTIMATE_ERROR))
    assert row_estimate.split()[-2:] == ['9', '2.25']
    assert "run 'run_a'" in text and 'controller ccc_local' in text and 'plant ideal' in text
    assert 't = 0.5 .. 10 s' in text and '9501 samples' in text


def test_format_comparison_puts_ours_next_to_the_paper_with_ratios():
    """NURBS runs meet Table 3, quintic runs Table 4; the ratio ours/paper is printed."""
    tables = {'n': _table('n', 'nurbs', 2.0), 'q': _table('q', 'quintic_spline', 10.0)}
    text = format_comparison(tables)
    block_n, block_q = text.split('== q ==')[0], text.split('== q ==')[1].split('== side')[0]
    assert 'Table 3' in block_n and 'Table 4' in block_q
    row = next(line for line in block_n.splitlines() if line.startswith(ROW_TRACKING_Y))
    # ours 2 / paper 27.792 = 0.0720, ours 0.5 / paper 4.721 = 0.106
    assert row.split()[-6:] == ['2', '27.792', '0.072', '0.5', '4.721', '0.106']
    row = next(line for line in block_q.splitlines() if line.startswith(ROW_CONTOUR_COMMANDED))
    # ours 30 / 39.72 = 0.755, ours 7.5 / 24.06 = 0.312
    assert row.split()[-6:] == ['30', '39.72', '0.755', '7.5', '24.06', '0.312']
    row = next(line for line in block_q.splitlines() if line.startswith(ROW_CONTOUR_EXACT))
    assert row.split()[-6:] == ['40', '-', '-', '10', '-', '-']
    assert PAPER_NOTE in text
    assert '== side by side (um) ==' in text
    plain = format_comparison(tables, paper=False)
    assert '27.792' not in plain and PAPER_NOTE not in plain


def test_format_comparison_contour_row_choice_and_overrides():
    """The paper's contour row can be set against another row; a run can be unmatched."""
    tables = {'n': _table('n', 'nurbs', 2.0), 'c': _table('c', 'circle', 1.0)}
    text = format_comparison(tables, paper_contour_row=ROW_CONTOUR_EXACT,
                             paper_tables={'n': PAPER_TABLE_4_QUINTIC})
    row = next(line for line in text.splitlines() if line.startswith(ROW_CONTOUR_EXACT))
    assert row.split()[-6:-3] == ['8', '39.72', '0.201']
    assert 'no published table for this path' in text
    with pytest.raises(ReportError, match='paper_contour_row'):
        format_comparison(tables, paper_contour_row='Contour error')
    with pytest.raises(ReportError, match='at least one'):
        format_comparison({})


def test_results_json_is_valid_and_round_trips(tmp_path):
    """write_json writes strict JSON; tables and metadata come back unchanged."""
    tables = {'n': _table('n', 'nurbs', 2.0), 'q': _table('q', 'quintic', 10.0)}
    metadata = {'feed_mm_s': np.float64(50.0), 'samples': np.arange(3), 'name': 'lemniscate'}
    data = results_to_json(tables, metadata)
    assert data['scenario'] == {'feed_mm_s': 50.0, 'samples': [0, 1, 2], 'name': 'lemniscate'}
    assert data['runs']['n']['paper_table'] == 'table3_nurbs'
    assert data['runs']['q']['ratios'][ROW_TRACKING_Z]['max'] == pytest.approx(20.0 / 117.13)
    assert data['runs']['q']['ratios'][ROW_CONTOUR_COMMANDED]['paper_row'] == 'Contour error'
    assert data['paper']['table4_quintic']['rows'][2] == {
        'name': 'Contour error', 'max_um': 39.72, 'rms_um': 24.06}
    path = write_json(tmp_path / 'out' / 'results.json', tables, metadata)
    loaded = json.loads(path.read_text(encoding='utf-8'))
    assert loaded == data
    assert tables_from_json(loaded) == tables
    with pytest.raises(ReportError, match='not JSON-serialisable'):
        results_to_json(tables, {'bad': float('nan')})
    with pytest.raises(ReportError, match='schema'):
        tables_from_json({'schema': 'other'})


def test_find_self_crossing_of_the_lemniscate():
    """The polyline crossing is within the chord error h^2 k_max / 8 of the true double point."""
    samples = _lemniscate(np.linspace(0.0, 2.0 * math.pi, 2001))
    crossing = find_self_crossing(samples[:, 1:])
    h = float(np.max(np.linalg.norm(np.diff(samples, axis=0), axis=1)))
    np.testing.assert_allclose(crossing, CENTRE_M[1:], rtol=0.0,
                               atol=h ** 2 * KAPPA_MAX_PER_M / 8.0)
    circle = np.column_stack((np.cos(np.linspace(0, 2 * math.pi, 500)),
                              np.sin(np.linspace(0, 2 * math.pi, 500))))
    assert find_self_crossing(circle) is None
    with pytest.raises(PlotError, match='M >= 8'):
        find_self_crossing(circle[:3])


def test_path_normal_deviation_on_a_circle():
    """Points at radius R + d have normal deviation d (radial) up to h^2 / (8 R) + h^2 / (8 R)."""
    radius = 0.1
    phi = np.linspace(0.0, 2.0 * math.pi, 1001)
    path = np.column_stack((np.zeros(phi.size), radius * np.cos(phi), radius * np.sin(phi)))
    rng = np.random.default_rng(3)
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, 400))
    offsets = rng.uniform(-50e-6, 50e-6, angles.size)
    points = np.column_stack((np.zeros(angles.size), (radius + offsets) * np.cos(angles),
                              (radius + offsets) * np.sin(angles)))
    h = radius * (phi[1] - phi[0])
    # chord sagitta h^2 / (8 R) plus the nearest-sample angle error (R + d) (h / 2R)^2 / 2.
    tolerance = h ** 2 / (8.0 * radius) + (radius + 50e-6) * (h / (2.0 * radius)) ** 2 / 2.0
    for sequential in (True, False):
        foot, deviation = path_normal_deviation(points, path, sequential=sequential)
        radial = points[:, 1:] / np.linalg.norm(points[:, 1:], axis=1)[:, None]
        signed = np.sum(deviation[:, 1:] * radial, axis=1)
        np.testing.assert_allclose(signed, offsets, rtol=0.0, atol=tolerance)
        np.testing.assert_allclose(np.linalg.norm(foot[:, 1:], axis=1), radius, rtol=0.0,
                                   atol=2.0 * tolerance)


def test_path_normal_deviation_follows_the_branch_at_the_crossing():
    """A time series through the crossing keeps the branch; a global search would jump."""
    path = _lemniscate(np.linspace(0.0, 2.0 * math.pi, 3001))
    offset = 5e-6
    s = np.linspace(math.pi / 2 - 0.05, math.pi / 2 + 0.05, 401)
    on_path = _lemniscate(s)
    tangent = np.gradient(on_path, axis=0)
    normal = np.column_stack((np.zeros(s.size), -tangent[:, 2], tangent[:, 1]))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    points = on_path + offset * normal
    _, deviation = path_normal_deviation(points, path, sequential=True)
    h = float(np.max(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    # Same bound as on the circle with the largest curvature: 2 h^2 k_max / 8 + 1 nm slack.
    np.testing.assert_allclose(np.linalg.norm(deviation, axis=1), offset, rtol=0.0,
                               atol=h ** 2 * KAPPA_MAX_PER_M / 4.0 + 1e-9)
    _, global_deviation = path_normal_deviation(points, path, sequential=False)
    assert np.max(np.abs(np.linalg.norm(global_deviation, axis=1) - offset)) > 1e-6


def test_auto_exaggeration_is_a_power_of_ten():
    """10 um on a 200 mm path with a 5 % target gives x1000; nothing to show gives x1."""
    assert auto_exaggeration(10e-6, 0.2) == 1000.0
    assert auto_exaggeration(30e-6, 0.2) == 100.0
    assert auto_exaggeration(0.0, 0.2) == 1.0
    assert auto_exaggeration(1.0, 0.2) == 1.0


def _record(label: str, path_name: str, amplitude_m: float) -> RunRecord:
    """
    Build a run along the lemniscate with a sinusoidal tracking error.

    :param label: run label.
    :param path_name: path name.
    :param amplitude_m: amplitude of the error.
    :return: the record.
    """
    t = np.linspace(0.0, 6.0, 3001)
    desired = _lemniscate(2.0 * math.pi * t / 6.0)
    actual = desired + np.column_stack((np.zeros(t.size), amplitude_m * np.sin(3.0 * t),
                                        amplitude_m * np.cos(5.0 * t)))
    distance = np.linalg.norm(actual - desired, axis=1)
    return RunRecord(label=label, path_name=path_name, controller_name='ccc_local',
                     plant_name='ideal', t_s=t, x_desired_m=desired, x_actual_m=actual,
                     u_desired=t / 6.0, contour_error_commanded_m=distance,
                     contour_error_exact_m=None if path_name == 'none' else 2.0 * distance,
                     contour_estimate_m=distance, metadata={})


def _png_size(path) -> tuple[int, int]:
    """
    Check the PNG signature and read the image size from the IHDR chunk.

    :param path: the file.
    :return: (width, height) in pixels.
    """
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert data[12:16] == b'IHDR'
    return struct.unpack('>II', data[16:24])


def test_plots_write_non_empty_pngs_and_leave_no_figures(tmp_path):
    """Each plot writes a PNG of the figure's size with drawn content; no figure stays open."""
    pyplot.close('all')
    runs = [_record('nurbs_run', 'nurbs', 5e-6), _record('quintic_run', 'quintic', 30e-6)]
    path = _lemniscate(np.linspace(0.0, 2.0 * math.pi, 2001))
    exact = CENTRE_M + (path - CENTRE_M) * (1.0 + 2e-4)
    outputs = {
        plot_paths(runs, path, exact, tmp_path / 'fig' / 'paths.png'): (13.0, 7.0),
        plot_tracking_errors(runs[0], tmp_path / 'tracking.png'): (10.0, 6.0),
        plot_contour_comparison(runs, tmp_path / 'contour.png'): (10.0, 5.5),
        plot_contour_comparison(runs, tmp_path / 'exact.png', kind='exact'): (10.0, 5.5),
    }
    for out, (width_in, height_in) in outputs.items():
        assert out.is_file() and out.stat().st_size > 20_000, out
        assert _png_size(out) == (round(width_in * 120), round(height_in * 120))
        pixels = mpl_image.imread(out)
        # A blank figure is all white; lines, text and grids make well over 2 % non-white.
        non_white = np.mean(np.any(pixels[:, :, :3] < 0.9, axis=2))
        assert non_white > 0.02, (out, non_white)
    assert pyplot.get_fignums() == []


def test_plots_reject_bad_input(tmp_path):
    """No records, missing series, unknown kinds and bad samples raise PlotError."""
    run = _record('r', 'none', 5e-6)
    path = _lemniscate(np.linspace(0.0, 2.0 * math.pi, 201))
    with pytest.raises(PlotError, match='at least one'):
        plot_contour_comparison([], tmp_path / 'x.png')
    with pytest.raises(PlotError, match='has no contour_error_exact_m'):
        plot_contour_comparison([run], tmp_path / 'x.png', kind='exact')
    with pytest.raises(PlotError, match='kind must be one of'):
        plot_contour_comparison([run], tmp_path / 'x.png', kind='true')
    with pytest.raises(PlotError, match='path_samples must have shape'):
        plot_paths([run], path[:, 1:], None, tmp_path / 'x.png')
    with pytest.raises(PlotError, match='exaggeration'):
        plot_paths([run], path, None, tmp_path / 'x.png', exaggeration=0.0)
    assert not (tmp_path / 'x.png').exists()
    assert pyplot.get_fignums() == []


def test_plot_paths_without_crossing_or_exact_curve(tmp_path):
    """A circle (no crossing, no exact curve) still gives a figure."""
    phi = np.linspace(0.0, 2.0 * math.pi, 400)
    circle = CENTRE_M + np.column_stack((np.zeros(phi.size), 0.05 * np.cos(phi),
                                         0.05 * np.sin(phi)))
    t = np.linspace(0.0, 1.0, phi.size)
    run = RunRecord(label='c', path_name='circle', controller_name='pd', plant_name='ideal',
                    t_s=t, x_desired_m=circle, x_actual_m=circle * (1 + 1e-5), u_desired=t,
                    contour_error_commanded_m=np.zeros(t.size), contour_error_exact_m=None,
                    contour_estimate_m=np.zeros(t.size))
    out = plot_paths([run], circle, None, tmp_path / 'circle.png')
    assert _png_size(out) == (1560, 840)


def test_error_table_of_a_record_feeds_the_report():
    """compute_error_table output formats without error and carries the record's names."""
    table = compute_error_table(_record('nurbs_run', 'nurbs', 5e-6))
    text = format_comparison({table.label: table})
    assert "run 'nurbs_run'" in text and 'Table 3' in text


def test_plot_labels_must_match_the_runs(tmp_path):
    """One legend text per run; a wrong count is refused before anything is drawn."""
    runs = [_record('nurbs_run', 'nurbs', 5e-6), _record('quintic_run', 'quintic', 30e-6)]
    with pytest.raises(PlotError, match=r'one text per run \(2\), got 1'):
        plot_contour_comparison(runs, tmp_path / 'x.png', labels=['only one'])
    out = plot_contour_comparison(runs, tmp_path / 'y.png', labels=['NURBS', 'quintic'],
                                  title='NURBS or quintic?', log_scale=True)
    assert out.is_file() and not (tmp_path / 'x.png').exists()
