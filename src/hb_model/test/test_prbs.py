"""The PRBS pair's sequences: scipy's maximum-length sequences, bit for bit, made without scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import max_len_seq

from hb_model.prbs import MLS_TAPS, PRBS_ORDER, PrbsPair, max_length_sequence


@pytest.mark.parametrize("order", sorted(MLS_TAPS))
def test_the_sequence_is_scipys_maximum_length_sequence(order):
    assert np.array_equal(np.array(max_length_sequence(order)), max_len_seq(order)[0])


@pytest.mark.parametrize("order", [17, 40])
def test_longer_registers_are_scipys_own(order):
    if order > 32:
        with pytest.raises(ValueError, match="nbits must be between"):
            max_length_sequence(order)
    else:
        assert np.array_equal(np.array(max_length_sequence(order)), max_len_seq(order)[0])


def test_the_pair_is_two_uncorrelated_balanced_sequences_inside_its_window():
    pair = PrbsPair(rate=100.0, start=2.0, duration=40.95)
    t = 2.0 + (np.arange(4095) + 0.5) / 100.0
    bits = pair.series(t)
    assert set(np.unique(bits)) == {-1.0, 1.0}
    assert abs(bits[:, 0].sum()) == 1 and abs(float(bits[:, 0] @ bits[:, 1])) <= 1 + 4095 * 0.01
    assert pair.at(1.999) == (0.0, 0.0) and pair.at(2.0 + 40.95) == (0.0, 0.0)
    assert pair.order == PRBS_ORDER
