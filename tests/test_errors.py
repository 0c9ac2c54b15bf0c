"""The hints of error messages: a close match among the choices, or the choices alone."""

import pytest

from hte_sweep.errors import close_match, hint


@pytest.mark.parametrize("given, choices, expected", [
    ("integrater", ["models", "integrator", "dt"], "integrator"),
    ("Z", ["x", "y", "z"], "z"),  # below difflib's cutoff, but only the case differs
    ("RK4", ["rk4", "newmark"], "rk4"),
    ("euler", ["rk4", "newmark", "exact", "harmonic"], None),
    (3, ["3", "4"], None),  # not a name: nothing to misspell
    (None, ["auto", "off"], None),
])
def test_close_match(given, choices, expected):
    assert close_match(given, choices) == expected


def test_hint_puts_the_listing_in_brackets_after_a_suggestion():
    assert hint("workres", ("workers", "address"), "allowed: workers, address") \
        == "; did you mean 'workers'? (allowed: workers, address)"
    assert hint("nodes", ("workers", "address"), "allowed: workers, address") == "; allowed: workers, address"

