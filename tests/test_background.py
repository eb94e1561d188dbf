"""planner.solve.background: a call computed in a low-priority child, never changing its result."""

import os
import signal
import time

import numpy as np
import pytest

from planner.solve.background import NICENESS, BackgroundCall

pytestmark = pytest.mark.skipif(os.name != "posix", reason="needs fork")


def _pid_and_niceness():
    return os.getpid(), os.nice(0)


def test_the_value_comes_from_a_child_at_low_priority():
    with BackgroundCall(_pid_and_niceness) as call:
        assert call._conn.poll(10)  # answered on its own, before being asked
        pid, niceness = call.result()
    assert pid != os.getpid()
    assert niceness == min(os.nice(0) + NICENESS, 19)




def _fails():
    raise ValueError("bad row 3")


class _Unpicklable(Exception):
    def __init__(self, message, distance):  # pickles, but does not unpickle
        super().__init__(message)
        self.distance = distance


def _raises_unpicklable():
    raise _Unpicklable("3 mm short", 0.003)


@pytest.mark.parametrize("function, error, message", [
    (_fails, ValueError, "bad row 3"),
    # recv() cannot rebuild this one (TypeError): the call is made here, so the caller still
    # gets the call's own exception
    (_raises_unpicklable, _Unpicklable, "3 mm short")], ids=["raised", "does-not-unpickle"])
def test_an_exception_of_the_call_is_raised_by_result(function, error, message):
    with BackgroundCall(function) as call:
        with pytest.raises(error, match=message):
            call.result()


@pytest.mark.parametrize("in_the_child", [lambda: os._exit(1), lambda: _raise(MemoryError)],
                         ids=["dies", "fails-alone"])
def test_what_goes_wrong_in_the_child_alone_is_not_the_result(in_the_child):
    # a child that dies without answering, or fails where this process would not (e.g. a
    # MemoryError in the forked copy): the call made here decides
    parent = os.getpid()

    def call():
        if os.getpid() != parent:
            in_the_child()
        return "computed here"

    with BackgroundCall(call) as background:
        assert background.result() == "computed here"


def _raise(error):
    raise error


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
    from planner.config.files import PAPER_CONFIG
    from planner.solve.refine import paper_start, refine

    problem = load_problem(PAPER_CONFIG)
    shape, theta = problem.trajectory.neutral_shape(), problem.ik.joints
    here = refine(problem, shape, theta, np.inf)
    with BackgroundCall(lambda: paper_start(problem)) as call:
        there = refine(problem, shape, theta, np.inf, paper=call.result)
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


def _slow_niceness():
    time.sleep(0.5)
    return os.getpid(), os.nice(0)


def test_an_unfinished_child_gets_the_callers_priority_back_or_the_call_is_made_here():
    # asked before it could finish: at nice 19 the child could be starved by other programs
    # for as long as they run; it must either run at this process's priority or not matter
    with BackgroundCall(_slow_niceness) as call:
        pid, niceness = call.result()
    assert pid == os.getpid() or niceness == os.nice(0)


def test_a_signal_in_the_local_stages_keeps_the_search_plan():
    # what a Ctrl-C or SIGTERM during the refine does (the signal handler raises there): the
    # plan is the search's best, marked interrupted, so the command line saves it (130/143)
    from planner.api import load_problem
    from planner.config.files import PAPER_CONFIG
    from planner.results.outcome import finish
    from planner.solve.plan import optimize

    def stage(name):
        if name == "refine":
            raise KeyboardInterrupt

    problem = load_problem(PAPER_CONFIG)
    plan = optimize(problem, "pso", seed=0, generations=2, workers=2, stage_callback=stage)
    assert plan.interrupted and plan.optimization.status == "interrupted"
    assert plan.refinement is None and plan.theta_final is None
    np.testing.assert_array_equal(plan.x, plan.optimization.x)
    outcome = finish(plan)
    assert np.isfinite(outcome.fitness) and outcome.reached
