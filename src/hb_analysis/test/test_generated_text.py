from hb_analysis.generated_text import differences, words_differ


def test_the_same_words_with_figures_inside_the_tolerance_agree():
    assert differences("settles in 87 ms, offset 15.965 um", "settles in 88 ms, offset 15.955 um", 0.02) == []


def test_a_figure_outside_the_tolerance_is_named():
    (problem,) = differences("settles in 87 ms, offset 15.965 um", "settles in 95 ms, offset 15.955 um", 0.02)
    assert problem.startswith("87 committed, 95 computed")


def test_other_words_are_a_difference_whatever_the_figures():
    assert words_differ("holds | 1.0", "does not hold | 1.0")
    assert differences("holds | 1.0", "does not hold | 1.0", 1.0)
    assert not words_differ("a 1 b 2.5e-3", "a 7 b 9")
