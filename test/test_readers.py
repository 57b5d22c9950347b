"""nodes/readers.py: the plant's cached "has this publisher a reader" answer."""
import pytest

from mr_halfcar_ros.nodes.readers import MatchedReaders


class Graph:
    """A publisher's matched-reader count that the test changes, counting the queries."""

    def __init__(self) -> None:
        self.readers = 0
        self.queries = 0

    def count(self) -> int:
        self.queries += 1
        return self.readers


def test_dds_is_asked_once_every_n_calls():
    g = Graph()
    r = MatchedReaders(g.count, every=16)
    answers = [r.any() for _ in range(160)]
    assert g.queries == 10 and not any(answers)


def test_a_reader_that_matches_is_seen_within_n_calls_and_at_once_after_a_refresh():
    g = Graph()
    r = MatchedReaders(g.count, every=8)
    for _ in range(3):
        assert not r.any()
    g.readers = 1
    seen_after = next(i for i in range(1, 9) if r.any())
    assert seen_after == 8 - 3 + 1            # the first query after the 8-call window
    g.readers = 0
    assert r.any()                            # cached until the next query
    assert not r.refresh() and not r.any()    # a refresh asks now


def test_every_must_be_positive():
    with pytest.raises(ValueError, match="every"):
        MatchedReaders(lambda: 0, every=0)
