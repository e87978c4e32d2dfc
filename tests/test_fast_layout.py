"""The C↔Python contract field by field: every ctypes field lies at the offset (and has the size) the C's own
``offsetof`` / ``sizeof`` give it, so two swapped fields of one type — invisible to a size check — are
refused at load."""

from __future__ import annotations

import ctypes

import pytest

from crane_dynamics.fast.build import FastBackendError
from crane_dynamics.fast.kernel import LAYOUT_MIRRORS, FastDynamics, c_field_layout, check_field_layout


@pytest.fixture(scope="module")
def lib():
    from crane_dynamics.model import default_crane

    return FastDynamics(default_crane()).lib


def test_every_shared_field_lies_where_the_c_has_it(lib):
    layout = c_field_layout(lib)
    mirrored = {(m.__name__, name) for m in LAYOUT_MIRRORS for name, _ in m._fields_}
    assert set(layout) == mirrored  # the C's table lists exactly the mirrored fields
    for mirror in LAYOUT_MIRRORS:
        for name, _ in mirror._fields_:
            field = getattr(mirror, name)
            assert layout[mirror.__name__, name] == (field.offset, field.size), (mirror.__name__, name)
    check_field_layout(lib)


def _same_typed_pair(mirror) -> tuple[int, int] | None:
    """The first two neighbouring fields of ``mirror`` with the same ctypes type."""
    fields = mirror._fields_
    for i in range(len(fields) - 1):
        if fields[i][1] is fields[i + 1][1]:
            return i, i + 1
    return None


@pytest.mark.parametrize("mirror", LAYOUT_MIRRORS, ids=lambda m: m.__name__)
def test_two_swapped_fields_of_one_type_are_refused(lib, mirror):
    pair = _same_typed_pair(mirror)
    if pair is None:
        pytest.skip(f"{mirror.__name__} has no two neighbouring fields of one type")
    i, j = pair
    fields = list(mirror._fields_)
    fields[i], fields[j] = fields[j], fields[i]
    swapped = type(mirror.__name__, (ctypes.Structure,), {"_fields_": fields})
    assert ctypes.sizeof(swapped) == ctypes.sizeof(mirror)  # a size check cannot tell
    first = rf"^{mirror.__name__}\.{fields[i][0]}"
    with pytest.raises(FastBackendError, match=first + r" is at byte \d+ .* in C and at byte"):
        check_field_layout(lib, (swapped,))


def test_a_field_missing_on_either_side_is_refused(lib):
    from crane_dynamics.fast.kernel import IkOutcome

    fewer = type("IkOutcome", (ctypes.Structure,), {"_fields_": IkOutcome._fields_[:-1]})
    with pytest.raises(FastBackendError, match=r"IkOutcome\.foot is in C and not in Python"):
        check_field_layout(lib, (fewer,))
    extended = [*IkOutcome._fields_, ("spare", ctypes.c_int)]
    more = type("IkOutcome", (ctypes.Structure,), {"_fields_": extended})
    with pytest.raises(FastBackendError, match=r"IkOutcome\.spare is in Python and not in C"):
        check_field_layout(lib, (more,))
    unknown = type("Unknown", (ctypes.Structure,), {"_fields_": [("x", ctypes.c_int)]})
    with pytest.raises(FastBackendError, match="no layout of Unknown"):
        check_field_layout(lib, (unknown,))
