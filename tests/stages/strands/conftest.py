"""Fixtures of the photo curls' and photo alignment's tests: the reference head and
straight strands hanging from the back of its scalp (:mod:`strand_views`)."""

import pytest

from hairstudio.head import HeadModel
from strand_views import back_strands


@pytest.fixture(scope="module")
def head():
    return HeadModel.reference()


@pytest.fixture(scope="module")
def straight(head):
    return back_strands(head)
