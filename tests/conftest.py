import os
import sys

import pytest
import torch

sys.path.insert(0, os.path.dirname(__file__))  # for `import _helpers`


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    yield
