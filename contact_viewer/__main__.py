"""``python -m contact_viewer``: the same as the ``contact-viewer`` command."""

import sys

from contact_viewer.cli import main

sys.exit(main())
