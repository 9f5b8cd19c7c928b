"""The diagnostics layout is self-describing and packs both ways."""

import numpy as np
import pytest

from ftc_msgs_py.layouts import DIAGNOSTIC_FIELDS, DIAGNOSTICS, Layout, unpack_labelled


def test_diagnostics_layout_has_every_field_once_with_joint_sized_blocks():
    names = [name for name, _, _ in DIAGNOSTIC_FIELDS]
    assert len(names) == len(set(names))
    assert DIAGNOSTICS.offsets["t"] == (0, 1)
    assert DIAGNOSTICS.offsets["q"] == (1, 2)
    # 3 scalar fields at the end (w_norm, compute_us, flags) + t, the rest 2 per joint
    n_scalar = sum(1 for _, per_joint, _ in DIAGNOSTIC_FIELDS if not per_joint)
    assert DIAGNOSTICS.size == n_scalar + 2 * (len(names) - n_scalar)


def test_pack_then_unpack_returns_the_values_and_nan_for_missing_blocks():
    values = {"t": 1.5, "q": [0.1, -0.2], "tau": [3.0, 4.0]}
    data = DIAGNOSTICS.pack(values)
    back = DIAGNOSTICS.unpack(data)
    assert back["t"][0] == 1.5
    np.testing.assert_array_equal(back["q"], [0.1, -0.2])
    np.testing.assert_array_equal(back["tau"], [3.0, 4.0])
    assert np.all(np.isnan(back["v1"]))


def test_message_layout_round_trips_through_labels_and_strides():
    msg_layout = DIAGNOSTICS.to_msg_layout()
    assert [d.label for d in msg_layout.dim] == [name for name, _ in DIAGNOSTICS.blocks]
    assert Layout.from_dims(msg_layout.dim) == DIAGNOSTICS
    data = DIAGNOSTICS.pack({"eps_e": [7.0, 8.0]})
    fields = unpack_labelled(msg_layout.dim, data)
    np.testing.assert_array_equal(fields["eps_e"], [7.0, 8.0])


def test_unpack_refuses_data_of_the_wrong_size():
    with pytest.raises(ValueError, match="layout expects"):
        DIAGNOSTICS.unpack(np.zeros(DIAGNOSTICS.size - 1))


def test_duplicate_block_names_are_refused():
    with pytest.raises(ValueError, match="duplicate block 'a'"):
        Layout((("a", 1), ("a", 2)))
