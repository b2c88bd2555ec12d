"""``python -m server.cli ...``: the `airship-studio` command."""

import sys

from server.cli.cli import main

sys.exit(main())
