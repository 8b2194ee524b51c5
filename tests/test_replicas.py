"""The search's replica sets (search_node/replicas.py): batches spread over the live replicas, a
lost replica's batch goes to another one, a replica found later gets batches, and a kind with no
replica left stops the run with its reasons."""
import threading

import pytest

from search_node.replicas import NoReplicaLeft, ReplicaLost, Replicas

pytestmark = pytest.mark.fast


def test_batches_go_to_the_least_busy_replica_and_each_answer_says_who_gave_it():
    replicas = Replicas("fwd", ["fwd_a", "fwd_b"], per_replica=1)
    inside, release = threading.Barrier(3), threading.Event()
    answers = []

    def send(name):
        inside.wait(10)  # both calls are in flight at once: one on each replica
        release.wait(10)
        return name.upper()

    threads = [threading.Thread(target=lambda: answers.append(replicas.call(send)))
               for _ in range(2)]
    for t in threads:
        t.start()
    inside.wait(10)
    release.set()
    for t in threads:
        t.join(10)
    assert sorted(answers) == [("FWD_A", "fwd_a"), ("FWD_B", "fwd_b")]
    assert replicas.served == {"fwd_a": 1, "fwd_b": 1}


def test_a_lost_replica_s_batch_is_answered_by_another_and_it_gets_no_more():
    replicas = Replicas("sim", ["sim_a", "sim_b"])
    sent = []

    def send(name):
        sent.append(name)
        if name == "sim_a":
            raise ReplicaLost("no answer in 5 s")
        return 42

    assert replicas.call(send) == (42, "sim_b")
    assert sent == ["sim_a", "sim_b"]  # one copy each: no batch answered twice
    assert replicas.live == ["sim_b"] and replicas.lost == {"sim_a": "no answer in 5 s"}
    replicas.offer(["sim_a"])  # seen again in the graph: a lost replica stays out of the run
    assert replicas.call(send) == (42, "sim_b") and replicas.served == {"sim_b": 2}


def test_an_error_of_the_batch_itself_is_raised_and_keeps_the_replica():
    replicas = Replicas("classifier", ["classifier_a"])
    with pytest.raises(ValueError, match="bad batch"):
        replicas.call(lambda name: (_ for _ in ()).throw(ValueError("bad batch")))
    assert replicas.live == ["classifier_a"] and not replicas.served


def test_no_replica_left_stops_with_every_reason():
    replicas = Replicas("fwd", ["fwd_a", "fwd_b"])

    def send(name):
        raise ReplicaLost(f"{name} left the graph")

    with pytest.raises(NoReplicaLeft, match="no fwd replica is left "
                       r"\(fwd_a: fwd_a left the graph; fwd_b: fwd_b left the graph\)"):
        replicas.call(send)
    with pytest.raises(NoReplicaLeft, match="none found"):
        Replicas("sim").call(send)


def test_a_replica_that_joins_late_takes_the_batch_waiting_for_room():
    replicas = Replicas("fwd", ["fwd_a"], per_replica=1)
    busy, release = threading.Event(), threading.Event()
    answers = []

    def slow(name):
        busy.set()
        release.wait(10)
        return name

    first = threading.Thread(target=lambda: answers.append(replicas.call(slow)))
    first.start()
    busy.wait(10)
    second = threading.Thread(target=lambda: answers.append(replicas.call(lambda name: name)))
    second.start()  # fwd_a is full: this batch waits for room
    assert not replicas.wait_for(2, 0.01)
    assert replicas.offer(["fwd_a", "fwd_b"]) == ["fwd_b"]
    second.join(10)
    assert answers == [("fwd_b", "fwd_b")]  # served while fwd_a still works
    release.set()
    first.join(10)
    assert replicas.served == {"fwd_a": 1, "fwd_b": 1} and replicas.capacity == 2


def test_replica_counts_are_read_per_kind_and_refused_clearly():
    from search_node.replicas import replica_counts
    assert replica_counts("") is None
    assert replica_counts("auto") == {"sim": 1, "fwd": 1, "classifier": 1}
    assert replica_counts("3") == {"sim": 3, "fwd": 3, "classifier": 3}
    assert replica_counts("fwd=8, sim=2") == {"sim": 2, "fwd": 8, "classifier": 1}
    for bad in ("0", "-1", "gpu=2", "fwd=0", "fwd=x", "fwd"):
        with pytest.raises(ValueError, match="KIND=N"):
            replica_counts(bad)
