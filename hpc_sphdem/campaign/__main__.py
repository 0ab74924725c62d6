"""``python -m hpc_sphdem.campaign {campaign ...,aggregate-results} ...``: the campaign commands
without the package CLI (same arguments as ``hpc-sphdem``)."""
from .cli import main

raise SystemExit(main())
