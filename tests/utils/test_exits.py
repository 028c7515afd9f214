"""exit_within: the stop behind an error, on hand-built exception chains."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_cvae.pipeline.run_dir import Terminated
from torchrl_cvae.utils import exit_within


def raised(make):
    try:
        make()
    except BaseException as err:  # noqa: BLE001 - the tests inspect what came out
        return err
    raise AssertionError("nothing was raised")


def replaced(stop):
    def make():
        try:
            raise stop
        except BaseException:
            raise RuntimeError("an exit that failed on it")  # noqa: B904 - as library code does

    return raised(make)


@pytest.mark.parametrize(
    "stop", [SystemExit(144), SystemExit(-1), KeyboardInterrupt(), Terminated("stopped by SIGTERM")]
)
def test_the_stop_an_error_replaced_comes_back_as_a_fresh_copy(stop):
    found = exit_within(replaced(stop))
    assert type(found) is type(stop) and found.args == stop.args and found is not stop


def test_tensordicts_to_module_block_is_such_a_replacement():
    net = torch.nn.Linear(1, 1)

    def make():
        with TensorDict.from_module(net).to_module(net):
            raise SystemExit(144)

    err = raised(make)
    assert isinstance(err, RuntimeError) and "to boolean value" in str(err)
    assert exit_within(err).code == 144


def test_a_stop_several_errors_deep_is_found():
    def make():
        try:
            raise replaced(SystemExit(3))
        except RuntimeError:
            raise ValueError("and reported once more")  # noqa: B904

    assert exit_within(raised(make)).code == 3


def test_an_error_without_a_stop_a_stop_itself_and_generator_exit_are_returned_as_they_are():
    plain = raised(lambda: int("x"))
    assert exit_within(plain) is plain
    stop = SystemExit(1)
    assert exit_within(stop) is stop
    after_close = replaced(GeneratorExit())  # a generator's close is no stop of the process
    assert exit_within(after_close) is after_close


def test_a_chain_that_loops_ends():
    a, b = ValueError("a"), ValueError("b")
    a.__context__, b.__context__ = b, a
    assert exit_within(a) is a
