"""``python -m crl2rt``: the ``crl2rt`` command."""

import sys

from crl2rt.cli.main import main

sys.exit(main())
