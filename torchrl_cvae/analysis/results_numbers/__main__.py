"""``python -m torchrl_cvae.analysis.results_numbers``: see the package's docstring."""

import sys

from torchrl_cvae.analysis.results_numbers.cli import main

sys.exit(main())
