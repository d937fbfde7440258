"""Shared check of the controllers' parameter tests: one bad value, one problem that names it,
and the law refuses to be built."""

from dataclasses import replace

import pytest


def assert_one_named_problem(law: type, parameters, change: dict, names: tuple[str, ...]):
    problems = replace(parameters, **change).problems()
    assert len(problems) == 1
    for text in names:
        assert text in problems[0]
    with pytest.raises(ValueError, match=names[0].split()[0]):
        law(replace(parameters, **change))
