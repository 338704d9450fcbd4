"""How a number is written for people (steerlab.display.numbers), against hand-written text."""

import math

from steerlab.display.numbers import UNKNOWN, formatted, interval, number, percent


def test_numbers_and_unknowns():
    assert number(1.234) == "1.23"
    assert number(1.235, digits=1) == "1.2"
    assert number(0.5, sign=True) == "+0.50"
    assert number(-2.0, sign=True) == "-2.00"
    for unknown in (None, math.nan, math.inf, "x"):
        assert number(unknown) == UNKNOWN == "-"
        assert percent(unknown) == UNKNOWN


def test_percent_interval_and_a_format():
    assert percent(0.876) == "87.6%"
    assert percent(1.0, digits=0) == "100%"
    assert interval((-0.5, 1.25)) == "[-0.50, +1.25]"
    assert interval((1.0, 2.0), digits=1, sign=False) == "[1.0, 2.0]"
    assert interval((math.nan, 1.0)) == UNKNOWN and interval(None) == UNKNOWN
    assert formatted(0.8766, "{:.1%}") == "87.7%" and formatted(math.nan, "{:.1%}") == UNKNOWN
