"""`python -m youbot_drake` is the `youbot-drake` command."""

import sys

from youbot_drake.cli import main

sys.exit(main())
