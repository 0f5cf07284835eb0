"""The second process that draws figures (prr3jax.cli.figure_worker): the same files byte for byte, a
figure's error raised in the caller, a worker that dies replaced by drawing here, and no process
left behind."""

import os
import signal

import pytest

from prr3jax import paper_params
from prr3jax.cli import figure_worker as fw
from prr3jax.cli import plots
from prr3jax.cli import simulate as sim


@pytest.fixture(scope="module")
def runs():
    return [sim.simulate(paper_params(), example, 31) for example in sim.DEFAULT_EXAMPLES]


def _jobs(runs, directory, params=None):
    jobs = []
    for run in runs:
        (directory / run.example).mkdir(parents=True)
        jobs += plots.example_figure_jobs(run, directory / run.example, "png", 40, params=params)
    return jobs


def _files(directory):
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*.png"))}


@pytest.fixture
def worker(monkeypatch):
    monkeypatch.delenv(fw.NO_WORKER_ENV, raising=False)
    monkeypatch.setattr(fw, "available_cpus", lambda: 2)  # whatever this machine has
    with fw.FigureWorker() as worker:
        assert worker.running
        yield worker
    assert not worker.running


def test_worker_draws_the_same_files_as_this_process(runs, worker, tmp_path):
    params = paper_params()
    here = _jobs(runs, tmp_path / "here", params)
    both = _jobs(runs, tmp_path / "both", params)
    drawn_here = [
        plots.save_example_figures(r, tmp_path / "here" / r.example, "png", 40, params=params) for r in runs
    ]
    assert sum(drawn_here, []) == [job.path for job in here]
    by_worker = []
    draw = worker.draw
    worker.draw = lambda job: by_worker.append(job.path.name) or draw(job)
    assert fw.save_figures(both, worker) == [job.path for job in both]
    drawn = _files(tmp_path / "here")
    assert len(drawn) == 18 and drawn == _files(tmp_path / "both")
    # the overviews (which draw the robot with JAX) stay here; the worker drew some of the rest
    assert [job.path.stem for job in both if not job.shareable] == ["overview", "overview"]
    assert by_worker and "overview.png" not in by_worker
    assert worker.draw(both[0]) == drawn[str(both[0].path.relative_to(tmp_path / "both"))]


def test_a_figure_error_in_the_worker_is_raised_here(runs, worker, tmp_path):
    bad = fw.FigureJob(tmp_path / "bad.png", plots.quantity_figure, (runs[0], "no such load"), "png", 40)
    with pytest.raises(KeyError, match="no such load"):
        worker.draw(bad)
    assert worker.running  # the worker goes on after a figure's error
    with pytest.raises(KeyError, match="no such load"):
        fw.save_figures([bad] + _jobs(runs[:1], tmp_path), worker)


def test_a_worker_that_dies_is_replaced_by_drawing_here(runs, worker, tmp_path):
    jobs = _jobs(runs, tmp_path / "a")
    worker.draw(jobs[0])  # started and serving
    os.kill(worker._process.pid, signal.SIGKILL)
    worker._process.wait()
    assert fw.save_figures(jobs, worker) == [job.path for job in jobs]
    assert not worker.running
    reference = _jobs(runs, tmp_path / "b")
    fw.save_figures(reference)
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    with pytest.raises(fw.WorkerGone):
        worker.draw(jobs[0])


def test_no_worker_on_one_cpu_or_when_switched_off(monkeypatch):
    monkeypatch.setattr(fw, "available_cpus", lambda: 1)
    assert not fw.FigureWorker().running
    monkeypatch.setattr(fw, "available_cpus", lambda: 2)
    monkeypatch.setenv(fw.NO_WORKER_ENV, "1")
    assert not fw.FigureWorker().running
