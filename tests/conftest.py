"""Test-wide settings."""

import pytest
import torch as th


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    # Tiny networks run many times slower with several threads competing on a 2-core machine
    previous = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(previous)
