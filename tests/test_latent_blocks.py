"""Latents between the nodes of one host in shared-memory blocks (ros_glue/latent_blocks.py): the
same values as in the message, only for a search that runs here, never a file outside its prefix,
and nothing left behind."""
import os
import subprocess
import sys

import numpy as np
import pytest

from phyre_msgs.srv import Rollout, Score
from ros_glue import convert, latent_blocks
from ros_glue.latent_blocks import SHM, BlockError, SearchBlocks

pytestmark = pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")


def _ours(blocks):
    return sorted(p.name for p in SHM.glob(blocks.prefix + "*"))


@pytest.fixture
def blocks():
    made = SearchBlocks()
    yield made
    made.close()
    assert not list(SHM.glob(f"{latent_blocks._PREFIX}{os.getpid()}_*"))


def test_latents_go_in_a_block_for_a_search_on_this_host_and_read_back_the_same(blocks):
    latents = np.random.default_rng(0).random((7, 3, 4, 2, 2), dtype=np.float32)
    response = Rollout.Response()
    convert.set_latents(response, latents, blocks.prefix)
    assert response.latents_shm.startswith(blocks.prefix) and not len(response.latents)
    assert list(response.latent_shape) == list(latents.shape)
    back = convert.latents_of(response)
    assert back.dtype == np.float32 and back.flags.writeable and np.array_equal(back, latents)
    request = convert.score_request(np.zeros((7, 1, 8, 8), np.uint8), None,
                                    (response.latents, response.latent_shape,
                                     response.latents_shm), np.zeros((7, 3), np.float32))
    assert request.latents_shm == response.latents_shm
    assert np.array_equal(convert.latents_of(request), latents)
    latent_blocks.release_block(response.latents_shm)
    with pytest.raises(BlockError, match=latent_blocks.NOT_HERE):
        convert.latents_of(request)  # released: no request names it any more
    assert len(_ours(blocks)) == 2  # the probe and the released block
    # The forward model's next batch goes over the released block's pages, a smaller one too,
    # which leaves the block as large as it was (the next full batch needs no new pages).
    smaller = latents[:3, :2] * 2
    again = Rollout.Response()
    convert.set_latents(again, smaller, blocks.prefix)
    assert again.latents_shm != response.latents_shm and len(_ours(blocks)) == 2
    assert np.array_equal(convert.latents_of(again), smaller)
    assert (SHM / again.latents_shm).stat().st_size == latents.nbytes
    latent_blocks.release_block(again.latents_shm)
    larger = np.concatenate([latents, latents])  # a larger batch grows the block
    convert.set_latents(again, larger, blocks.prefix)
    assert np.array_equal(convert.latents_of(again), larger) and len(_ours(blocks)) == 2
    assert (SHM / again.latents_shm).stat().st_size == larger.nbytes
    blocks.remove_all()
    assert _ours(blocks) == [blocks.prefix + latent_blocks.PROBE]


def _mapped_files(blocks) -> list[str]:
    with open("/proc/self/maps") as maps:
        return [line.split()[-2 if line.rstrip().endswith("(deleted)") else -1]
                for line in maps if blocks.prefix in line]


def test_a_block_written_over_is_read_through_the_same_mapping_and_gone_ones_are_unmapped(blocks):
    """Each batch over a released block reaches the classifier at the pages of the batch before,
    with that batch's values; a block removed is no longer mapped after the next request."""
    rng = np.random.default_rng(2)
    # A full batch, a task's last and smaller one, a full one again: all on the same pages.
    batches = [rng.random((n, 2, 3), dtype=np.float32) for n in (5, 2, 5)]
    response = Rollout.Response()
    seen = []
    for batch in batches:
        convert.set_latents(response, batch, blocks.prefix)
        seen.append(convert.latents_of(response))
        assert np.array_equal(seen[-1], batch) and np.shares_memory(seen[0], seen[-1])
        latent_blocks.release_block(response.latents_shm)
    assert len(_mapped_files(blocks)) == 1  # one file, mapped once for writing and reading
    blocks.remove_all()
    convert.latents_of(Rollout.Response())  # any next request, a block's or not
    del seen  # the last arrays on the old mapping
    assert not _mapped_files(blocks)


def test_latents_stay_in_the_message_without_a_search_here(blocks):
    latents = np.ones((2, 3), np.float32)
    elsewhere = blocks.prefix.replace(blocks.prefix.split("_")[-2], "0123abcd")  # no probe
    for prefix in ("", elsewhere, "../../tmp/x_"):
        response = Rollout.Response()
        convert.set_latents(response, latents, prefix)
        assert response.latents_shm == "" and np.array_equal(convert.latents_of(response), latents)
    convert.set_latents(response, None, blocks.prefix)
    assert convert.latents_of(response) is None and response.latents_shm == ""
    assert _ours(blocks) == [blocks.prefix + latent_blocks.PROBE]


def test_a_request_names_only_blocks_and_their_size_must_fit_the_shape(blocks):
    request = Score.Request(latent_shape=[2, 3])
    for name in ("../etc/passwd", "fastrtps_port7000", blocks.prefix + "probe", "x"):
        request.latents_shm = name
        with pytest.raises(BlockError, match="not a latents block name"):
            convert.latents_of(request)
    response = Rollout.Response()
    convert.set_latents(response, np.ones((2, 3), np.float32), blocks.prefix)
    request.latents_shm, request.latent_shape = response.latents_shm, [2, 4]
    with pytest.raises(BlockError, match="holds 24 bytes, fewer than the 32"):
        convert.latents_of(request)
    planted = SHM / f"{blocks.prefix}1_1"
    planted.symlink_to("/etc/hostname")
    request.latents_shm, request.latent_shape = planted.name, [1]
    with pytest.raises(BlockError, match="not a plain file"):
        convert.latents_of(request)
    blocks.remove_all()
    assert _ours(blocks) == [blocks.prefix + latent_blocks.PROBE]


def test_a_full_shared_memory_sends_the_latents_in_the_message(blocks, monkeypatch):
    import errno

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(latent_blocks.os, "posix_fallocate", full)
    response = Rollout.Response()
    convert.set_latents(response, np.ones((2, 3), np.float32), blocks.prefix)
    assert response.latents_shm == "" and len(response.latents) == 6
    assert _ours(blocks) == [blocks.prefix + latent_blocks.PROBE]  # no half-written block


def test_a_killed_searchs_blocks_are_removed_by_the_next_search():
    script = ("import numpy as np, os; from ros_glue import convert; "
              "from ros_glue.latent_blocks import SearchBlocks; from phyre_msgs.srv import Rollout; "
              "b = SearchBlocks(); r = Rollout.Response(); "
              "convert.set_latents(r, np.ones((4, 4), np.float32), b.prefix); "
              "print(b.prefix, flush=True); os.kill(os.getpid(), 9)")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    prefix = done.stdout.split()[0]
    assert len(list(SHM.glob(prefix + "*"))) == 2  # its probe and one block, left behind
    later = SearchBlocks()
    try:
        assert not list(SHM.glob(prefix + "*"))
    finally:
        later.close()


def test_a_classifier_on_another_host_gets_the_latents_in_the_message(blocks):
    """The search sends a batch's block name to the classifier; one that cannot find the block
    says so, and the search sends the same latents again in the message; the block is released
    once the batch is recorded."""
    from search_node.node import GraphPipeline

    class Node:
        pass
    node = Node()
    node.blocks = blocks
    pipeline = GraphPipeline(node)
    latents = np.random.default_rng(1).random((3, 2, 4), dtype=np.float32)
    response = Rollout.Response()
    convert.set_latents(response, latents, blocks.prefix)
    wire = {"latents": (response.latents, response.latent_shape, response.latents_shm)}
    sent = []

    def classifier_elsewhere(srv_type, role, service, request, served=None):
        sent.append((request.latents_shm, np.array(request.latents)))
        if request.latents_shm:
            raise RuntimeError(f"/cls/score: {latent_blocks.NOT_HERE}: {request.latents_shm}")
        return Score.Response(success=True, classifier="c", scores=[0.5, 0.25, 0.125])
    pipeline._call = classifier_elsewhere
    scores = pipeline.score(np.zeros((3, 1, 8, 8), np.uint8), None, convert.latents_of(response),
                            np.zeros((3, 3), np.float32), [3], wire=wire)
    assert scores.tolist() == [[0.5, 0.25, 0.125]]
    assert sent[0][0] == response.latents_shm and not len(sent[0][1])
    assert sent[1][0] == "" and np.array_equal(sent[1][1], latents.ravel())
    assert (SHM / response.latents_shm).exists()  # until the batch is recorded too
    pipeline.release(wire)
    assert not (SHM / response.latents_shm).exists() and len(_ours(blocks)) == 2
