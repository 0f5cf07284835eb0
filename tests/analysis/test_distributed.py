"""Several processes (issue 18): two processes joined by ``jax.distributed`` over loopback (CPU
collectives: gloo) compute ``load_map``, ``peak_map`` (a stack of two designs), ``sweep`` and
``capacity_map``; the result process 0 writes must equal the one-process result bit for bit.

The grid (21 x 20 points, 4 orientations, 256-pose chunks) spans 7 chunks, so the two shares are
uneven (4 and 3 chunks) and the last chunk is partial; the 10 designs in batches of 4 are 3
batches (2 and 1, the last partial).
"""

from __future__ import annotations

import jax
import numpy as np
import pytest

import prr3jax as pj
from prr3jax.analysis import distributed
from prr3jax.cli import distributed_demo


@pytest.fixture(scope="module")
def one_process():
    return distributed_demo.compute()[0]


@pytest.fixture(scope="module")
def two_processes(tmp_path_factory):
    # the workers compile their own programs (a multi-process program is not the one-process
    # program of the session's cache); the timeout makes a hang fail instead of block
    path = distributed_demo.launch(2, tmp_path_factory.mktemp("distributed"), timeout=300)
    return dict(np.load(path))


def test_two_processes_over_loopback_give_the_one_process_result_bit_for_bit(one_process, two_processes):
    run = {k: v for k, v in two_processes.items() if k.startswith("run.")}
    # the workers really split the work, and refused a device list that leaves a process out
    assert run == {"run.processes": 2, "run.split": True, "run.refuses_partial_devices": True}
    shared = {k: v for k, v in two_processes.items() if not k.startswith("run.")}
    assert sorted(shared) == sorted(one_process)
    assert distributed_demo.identical(shared, one_process) == []
    # the compared maps are not trivial: reachable and out-of-reach poses, finite loads
    reach = one_process["load_map['reachable']"]
    assert reach.shape == (21, 20, 4) and reach.any() and not reach.all()
    assert np.isfinite(one_process["load_map['loads'].actuator"][reach]).any()
    assert one_process["peak_map['actuator']"].shape == (2, 21, 20, 3)
    assert one_process["sweep['objective']"].shape == (10,)
    payload = one_process["capacity_map['payload']"]
    assert payload.shape == (21, 20, 4) and np.isfinite(payload).any() and (payload > 0).any()


def test_process_share_cuts_contiguous_even_shares_in_process_order():
    shares = [distributed.process_share(7, p, 2) for p in range(2)]
    assert shares == [range(0, 4), range(4, 7)]
    assert [len(distributed.process_share(2, p, 3)) for p in range(3)] == [1, 1, 0]
    for count, n in ((0, 2), (5, 1), (10, 4), (3, 5)):
        items = [i for p in range(n) for i in distributed.process_share(count, p, n)]
        assert items == list(range(count))


def test_one_process_keeps_its_work_and_rejects_foreign_devices():
    assert distributed.split_devices(None) == (jax.local_devices(), False)
    assert distributed.split_devices(jax.local_devices()) == (jax.local_devices(), False)
    with pytest.raises(ValueError, match="devices: expected a sequence of jax devices"):
        distributed.split_devices(["cpu:0"])


def test_sweep_in_shares_on_one_process_equals_the_plain_sweep(one_process):
    # the share-and-gather path of sweep, run by one process (its share is every batch)
    *_, problem, designs = distributed_demo.inputs()
    shared = pj.sweep(problem, designs, batch_size=4, all_processes=True)
    assert (
        distributed_demo.identical(
            {f"sweep[{k!r}]": v for k, v in shared.items()},
            {k: v for k, v in one_process.items() if k.startswith("sweep")},
        )
        == []
    )
