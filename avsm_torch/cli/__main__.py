"""``python -m avsm_torch.cli``: the same as the ``avsm`` command."""
import sys

from . import main

sys.exit(main())
