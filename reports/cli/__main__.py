"""``python -m filter_zoo.reports.cli``: the ``filter-zoo`` command."""

import sys

from filter_zoo.reports.cli import main

# Guarded so that importing the module (the docs' API reference imports every module) runs nothing.
if __name__ == "__main__":
    sys.exit(main())
