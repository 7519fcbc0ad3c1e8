"""The transform's hash table: the home-slot layout and stash on real layouts, and the learned capacity.

The fields themselves do not depend on the table (keys sorted, rays in canonical order); these tests
check that the default table holds HCI-style layouts without growing, that keys sent to the stash give
the same field, and that a size a default transform had to grow to sticks to the next plain call.
"""

import numpy as np
import pytest
from test_froxelize import FLOAT_ARRAYS, INT_ARRAYS, random_lightfield

import froxwarp as fw
from benchmarks.common import hci_like_lightfield
from froxwarp.transform import forget_learned_capacities, froxelize


@pytest.fixture(scope="module")
def hci_small():
    # 9×9 × 128², shifted sensors, ~70 % background at 1e11 m: the layout where the earlier home slot
    # (power-of-two pitch, cell rows wrapped modulo the table) overflowed and grew the table on every call
    return hci_like_lightfield(9, 9, 128, baseline=0.1)


def assert_same_field(a, b):
    assert a.num_froxels == b.num_froxels
    for name in INT_ARRAYS + FLOAT_ARRAYS + ("ray_color",):
        np.testing.assert_array_equal(a.numpy(name), b.numpy(name), err_msg=name)


def test_plain_froxelize_of_an_hci_layout_does_not_grow_the_table(hci_small):
    forget_learned_capacities()
    assert (hci_small.depth > 1e10).mean() == pytest.approx(0.7, abs=0.02)
    first = froxelize(hci_small, device="cpu")
    second = froxelize(hci_small, device="cpu")
    assert first.info["hash_growths"] == 0 and second.info["hash_growths"] == 0
    assert first.info["hash_capacity"] == second.info["hash_capacity"]
    first.check_invariants(full=True)
    assert_same_field(first, second)


def test_stashed_keys_give_the_same_field(hci_small):
    """Two probes per region send many keys to the stash; a roomy table sends none: same field."""
    forget_learned_capacities()
    roomy = froxelize(hci_small, device="cpu", hash_capacity=1 << 22)
    assert roomy.info["hash_stash_rays"] == 0
    crowded = froxelize(hci_small, device="cpu", max_probes=2, hash_capacity=1 << 17)
    assert crowded.info["hash_stash_rays"] > 1000
    assert_same_field(roomy, crowded)


def test_grown_capacity_sticks_to_later_plain_calls():
    """One probe per region overflows the default table; the next plain froxelize of that layout starts
    at the size the first one grew to (a new workspace every call), another layout does not."""
    forget_learned_capacities()
    lf = random_lightfield(21, width=64, height=48)
    grown = froxelize(lf, device="cpu", max_probes=1)
    assert grown.info["hash_growths"] >= 1
    again = froxelize(lf, device="cpu", max_probes=1)
    assert again.info["hash_growths"] == 0
    assert again.info["hash_capacity"] == grown.info["hash_capacity"]
    assert_same_field(grown, again)
    resident = froxelize(fw.upload(lf, "cpu"), max_probes=1)  # an uploaded light field learns it too
    assert resident.info["hash_growths"] == 0
    other = random_lightfield(21, width=65, height=48)  # another image size: its own default
    assert froxelize(other, device="cpu").info["hash_capacity"] < grown.info["hash_capacity"]
    forget_learned_capacities()
    assert froxelize(lf, device="cpu", max_probes=1).info["hash_growths"] >= 1
