"""Functions compiled from text: their globals, and their lines in a traceback."""

import traceback

import pytest

from quadcosim.hotpaths import compiled_function

SOURCE = "def scaled(x):\n    a, b = x\n    return gain * a + b\n"


def test_a_compiled_function_reads_the_namespace_it_was_given():
    scaled = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0})
    assert scaled((2.0, 1.0)) == 7.0
    assert scaled.__module__ == "tests.example"


def test_a_traceback_through_a_compiled_function_shows_its_line():
    scaled = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0})
    with pytest.raises(ValueError) as caught:
        scaled((1.0, 2.0, 3.0))
    last = traceback.extract_tb(caught.value.__traceback__)[-1]
    assert (last.filename, last.lineno, last.line) == ("<tests.example.scaled>", 2, "a, b = x")


def test_variants_of_one_function_keep_their_own_lines():
    first = compiled_function("scaled", SOURCE, "tests.example", {"gain": 3.0}, variant="a")
    other = SOURCE.replace("a, b = x", "b, a = x")
    second = compiled_function("scaled", other, "tests.example", {"gain": 3.0}, variant="b")
    lines = []
    for function in (first, second):
        with pytest.raises(ValueError) as caught:
            function((1.0, 2.0, 3.0))
        lines.append(traceback.extract_tb(caught.value.__traceback__)[-1].line)
    assert lines == ["a, b = x", "b, a = x"]
