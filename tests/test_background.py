"""planner.background: a call computed in a low-priority child, never changing its result."""

import os
import signal
import time

import numpy as np
import pytest

from planner.background import NICENESS, BackgroundCall

pytestmark = pytest.mark.skipif(os.name != "posix", reason="needs fork")


def _pid_and_niceness():
    return os.getpid(), os.nice(0)


def test_the_value_comes_from_a_child_at_low_priority():
    with BackgroundCall(_pid_and_niceness) as call:
        pid, niceness = call.result()
    assert pid != os.getpid()
    assert niceness == min(os.nice(0) + NICENESS, 19)


def _fails():
    raise ValueError("bad row 3")


def test_an_exception_in_the_child_is_raised_by_result():
    with BackgroundCall(_fails) as call:
        with pytest.raises(ValueError, match="bad row 3"):
            call.result()


def test_a_child_that_dies_without_answering_is_replaced_by_the_call_here():
    parent = os.getpid()

    def dies_in_the_child():
        if os.getpid() != parent:
            os._exit(1)
        return "computed here"

    with BackgroundCall(dies_in_the_child) as call:
        assert call.result() == "computed here"


def _slow():
    time.sleep(60)


def test_leaving_the_block_stops_the_child_and_ctrl_c_is_not_its():
    with BackgroundCall(_slow) as call:
        child = call._proc
        os.kill(child.pid, signal.SIGINT)  # the user's Ctrl-C reaches the whole group
        os.kill(child.pid, signal.SIGTERM)
        time.sleep(0.2)
        assert child.is_alive()  # both ignored: this process decides
    assert not child.is_alive() and call._proc is None


def test_the_refine_is_the_same_with_its_paper_start_in_the_background():
    # the paper case's refine from the paper's plan as its own start: the background copy must
    # equal the one computed in this process, field by field (a dropped evaluation count or
    # another start chosen would show)
    from planner.api import load_problem
    from planner.refine import paper_start, refine

    problem = load_problem()
    shape, theta = problem.trajectory.neutral_shape(), problem.ik.joints
    here = refine(problem, shape, theta, np.inf)
    with BackgroundCall(lambda: paper_start(problem)) as call:
        there = refine(problem, shape, theta, np.inf, paper=call.result())
    assert here.start == there.start and here.evaluations == there.evaluations
    np.testing.assert_array_equal(here.shape, there.shape)
    np.testing.assert_array_equal(here.theta_final, there.theta_final)
    assert here.fitness == there.fitness and np.isfinite(here.fitness)


def test_no_process_to_be_had_means_the_call_is_made_here(monkeypatch):
    import multiprocessing.context

    def refuse(self):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(multiprocessing.context.ForkProcess, "start", refuse)
    with BackgroundCall(_pid_and_niceness) as call:
        pid, _ = call.result()
    assert pid == os.getpid()
