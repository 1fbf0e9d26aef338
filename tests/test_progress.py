"""Progress as lines when stderr is a log file (nohup, Slurm): rich prints nothing there
until the work ends."""
import pytest

from draco_cli.cli import common


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_log_lines_throttled_and_final(capsys):
    clock = Clock()
    log = common._LogLines("train", "steps", clock=clock)
    for step in range(1, 101):
        clock.t = step * 1.0                  # one step a second
        log.update(step, 200, f"total {1 / step:.3f}")
    log.close()
    lines = capsys.readouterr().err.splitlines()
    # One line per LOG_EVERY_S (none before the first), then the last state.
    assert len(lines) == int(100 // common.LOG_EVERY_S) + 1
    assert lines[0].startswith(f"train: {int(common.LOG_EVERY_S)}/200 steps")
    assert lines[-1].startswith("train: 100/200 steps (50 %), 1 steps/s, 0:01:40 elapsed, "
                                "0:01:40 left, total 0.010")


def test_log_lines_rate_starts_at_the_first_update(capsys):
    """A resumed run's first update is at step 500: the rate counts from there."""
    clock = Clock()
    log = common._LogLines("train", "steps", clock=clock)
    clock.t = 10.0
    log.update(500, 1000)
    clock.t = 10.0 + common.LOG_EVERY_S
    log.update(500 + int(common.LOG_EVERY_S) * 2, 1000)   # two steps a second
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and ", 2 steps/s," in lines[0]
    assert lines[0].endswith(f"{common._duration((1000 - 500 - 2 * common.LOG_EVERY_S) / 2)} left")


def test_log_lines_done_is_written_once(capsys):
    clock = Clock()
    log = common._LogLines("render car", "views", clock=clock)
    clock.t = 2.0
    log.update(4, 4)
    log.close()
    assert capsys.readouterr().err.splitlines() == [
        "render car: 4/4 views (100 %), 2 views/s, 0:00:02 elapsed"]


def test_progress_writes_lines_to_a_file(capsys):
    """pytest's captured stderr is not a terminal: the plain-line path is the one used. A
    short run prints its last line alone; one that fails, no progress line at all."""
    with common.progress("fuse", "views") as update:
        update(1, 3)
        update(3, 3)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("fuse: 3/3 views (100 %)")
    with pytest.raises(ValueError):
        with common.progress("fuse", "views") as update:
            update(1, 3)
            raise ValueError("a bad view")
    assert capsys.readouterr().err == ""


def test_rate_counts_from_the_first_update():
    # The terminal bar and the log lines share it: a run resumed at step 500 that has done
    # 40 more in 20 s runs at 2 steps/s, not 540 / 30.
    assert common._rate(540, 30.0, (500, 10.0), 30.0) == 2.0
    assert common._rate(500, 10.0, (500, 10.0), 10.0) == 50.0     # one update: from the start
    assert common._rate(0, 0.0, (0, 0.0), 0.0) == 0.0
