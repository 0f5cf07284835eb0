"""Progress bars in a log (not a terminal) end at their true total."""

from prr3jax.core.progress import progress


def _last_line(err: str) -> str:
    return [line for line in err.replace("\r", "\n").splitlines() if line.strip()][-1]


def test_bar_in_a_log_ends_at_its_total(capsys):
    assert list(progress(range(3), total=3, desc="load map")) == [0, 1, 2]
    assert "3/3" in _last_line(capsys.readouterr().err)


def test_final_evaluation_is_not_a_step(capsys):
    # optimize: ``steps`` steps, then one evaluation of the last iterate
    assert len(list(progress(range(201), total=200, desc="optimize"))) == 201
    err = capsys.readouterr().err
    assert "200/200" in _last_line(err) and "/201" not in err and "201/" not in err


def test_disabled_bar_is_silent(capsys):
    assert list(progress(range(3), total=3, enable=False)) == [0, 1, 2]
    assert list(progress(range(1), total=1)) == [0]
    assert capsys.readouterr().err == ""
