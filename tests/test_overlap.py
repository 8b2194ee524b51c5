"""The search's stage overlap (search_node/overlap.py): order, overlap, errors, stopping."""
import threading

import pytest

from search_node.overlap import end_turn, overlapped, wait_turn


def test_items_come_out_in_order_through_every_stage():
    out = list(overlapped(range(20), [lambda x: x + 1, lambda x: 10 * x, str]))
    assert out == [str(10 * (x + 1)) for x in range(20)]


def test_a_later_stage_runs_while_an_earlier_one_makes_the_next_item():
    # Item 0's second stage waits until item 1's first stage has run: a synchronous loop (one
    # item through all stages, then the next) would never get there and time out.
    first_stage_of_item_1 = threading.Event()

    def make(x):
        if x == 1:
            first_stage_of_item_1.set()
        return x

    def use(x):
        if x == 0 and not first_stage_of_item_1.wait(timeout=10):
            raise TimeoutError("the stages did not overlap")
        return x

    assert list(overlapped(range(3), [make, use])) == [0, 1, 2]


def test_two_calls_of_one_stage_are_under_way_at_once():
    both = threading.Barrier(2, timeout=10)  # breaks (and fails) unless two calls meet

    def call(x):
        both.wait()
        return x

    assert list(overlapped(range(4), [call], in_flight=2)) == [0, 1, 2, 3]


def test_an_error_reaches_the_consumer_at_its_item_and_stops_the_rest():
    seen = []

    def stage(x):
        seen.append(x)
        if x == 3:
            raise ValueError("bad item 3")
        return x

    got = []
    with pytest.raises(ValueError, match="bad item 3"):
        for x in overlapped(range(1000), [stage, lambda x: x]):
            got.append(x)
    assert got == [0, 1, 2]
    assert len(seen) < 20  # nothing started after the consumer stopped but the few under way


def test_every_stage_starts_its_items_in_order_though_earlier_ones_finish_out_of_order():
    item_1_made = threading.Event()
    started = []

    def make(x):  # item 0 finishes after item 1
        if x == 0 and not item_1_made.wait(timeout=10):
            raise TimeoutError("item 1 never ran beside item 0")
        if x == 1:
            item_1_made.set()
        return x

    def use(x):
        started.append(x)
        return x

    assert list(overlapped(range(6), [make, use], in_flight=2)) == list(range(6))
    assert started == list(range(6))


def test_a_stages_turns_come_in_item_order_though_a_later_call_gets_there_first():
    # Item 0 reaches its turn only after item 1 has started; item 1 goes straight for its turn.
    # Without turns, item 1 would take it first: item 0 would see that and record it.
    item_1_started, item_1_in_turn = threading.Event(), threading.Event()
    order = []

    def send(x):
        if x == 0:
            assert item_1_started.wait(timeout=10)
            item_1_in_turn.wait(timeout=0.5)  # it may not get there while item 0 has not
        if x == 1:
            item_1_started.set()
        wait_turn()
        if x == 1:
            item_1_in_turn.set()
        order.append(x)
        end_turn()
        return x

    assert list(overlapped(range(6), [send], in_flight=2)) == list(range(6))
    assert order == list(range(6))


def test_a_turn_ends_with_its_call_and_an_item_that_failed_earlier_holds_no_turn():
    def make(x):
        if x == 1:
            raise ValueError("item 1 failed")
        return x

    def use(x):  # item 0 never calls end_turn: its call's end ends its turn
        wait_turn()
        return x

    got = []
    with pytest.raises(ValueError, match="item 1 failed"):
        for x in overlapped(range(6), [make, use], in_flight=2):
            got.append(x)
    assert got == [0]


def test_outside_overlapped_turns_do_nothing():
    wait_turn()
    end_turn()
