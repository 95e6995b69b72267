"""The shared input checks: one wording per rule, the caller's error class."""

import math

import numpy as np
import pytest
from sr4c_contour.core.checks import (
    all_finite, finite_array, finite_scalar, first_non_finite, integer, labelled_non_finite,
    number, vector)
from sr4c_contour.core.errors import Sr4cError


class OwnError(Sr4cError):
    """The error a caller passes."""


def test_all_finite_settles_on_the_sum_and_looks_closer_when_it_overflows():
    """Finite entries whose sum overflows are finite; one NaN or inf anywhere is not."""
    assert all_finite(np.array([1e308, 1e308, -1.0]))  # the sum is inf, the entries are not
    assert all_finite(np.zeros((3, 3)))
    for bad in (math.nan, math.inf, -math.inf):
        values = np.ones((2, 3))
        values[1, 2] = bad
        assert not all_finite(values)
        assert first_non_finite(values) == 5
    assert not all_finite(np.array([math.inf, -math.inf]))  # a NaN sum
    assert first_non_finite(np.ones(3)) is None


def test_labelled_non_finite_names_the_first_bad_entry():
    """By label where there is one, by index otherwise, the value written plainly."""
    values = np.array([0.0, np.nan, np.inf])
    assert labelled_non_finite(values, ('a', 'b', 'c')) == 'b: nan'
    assert labelled_non_finite(values) == 'index 1: nan'
    assert labelled_non_finite(np.zeros(2)) == ''


@pytest.mark.parametrize('call, match', [
    (lambda: finite_array([1, 2], (3,), 'x', OwnError), r'x must have shape \(3,\), got shape'),
    (lambda: finite_array([1, np.nan, 2], (3,), 'x', OwnError), 'x has non-finite entries'),
    (lambda: finite_array('ab', (3,), 'x', OwnError), 'x must be a numeric array'),
    (lambda: finite_scalar(True, 'dt', OwnError), 'dt must be a finite number, got True'),
    (lambda: finite_scalar(math.inf, 'dt', OwnError), 'dt must be a finite number, got inf'),
    (lambda: number(-1.0, 'rate', OwnError, 0.0, 10.0), r'rate = -1.0 is outside \[0.0, 10.0\]'),
    (lambda: number(0.0, 'rate', OwnError, 0.0, strictly_positive=True), r'outside \(0.0'),
    (lambda: number('1', 'rate', OwnError), "rate must be a number, got '1'"),
    (lambda: integer(1.5, 'n', OwnError, 0, 3), 'n must be an integer, got 1.5'),
    (lambda: integer(4, 'n', OwnError, 0, 3), r'n = 4 is outside \[0, 3\]'),
    (lambda: vector([1, 2], 'f', OwnError, 3), r'f must have 3 entries, got shape \(2,\)'),
    (lambda: vector([], 'f', OwnError), 'f must have one or more entries'),
    (lambda: vector([1, -2, 3], 'f', OwnError), r'f must be 3 finite numbers >= 0, got \[1.0, '),
    (lambda: vector([1, 0], 'f', OwnError, strictly_positive=True), 'f must be 2 finite numbers '
                                                                    '> 0'),
    (lambda: vector([1, np.nan], 'f', OwnError), r'got \[1.0, nan\]'),
])
def test_each_check_raises_the_callers_error_naming_the_value(call, match):
    """The caller's class, the name, what was expected and what came."""
    with pytest.raises(OwnError, match=match):
        call()


def test_good_values_come_back_normalised():
    """Arrays as float64, numbers as float or int, vectors as tuples of floats."""
    assert finite_array([1, 2, 3], (3,), 'x', OwnError).dtype == np.float64
    assert finite_scalar(np.float32(0.5), 'x', OwnError) == 0.5
    assert type(number(np.int64(3), 'x', OwnError)) is float
    assert type(integer(np.int64(3), 'x', OwnError, 0, 3)) is int
    assert vector(np.array([0, 1]), 'x', OwnError, 2) == (0.0, 1.0)
