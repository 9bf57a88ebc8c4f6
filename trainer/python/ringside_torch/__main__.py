"""`python -m ringside_torch`: the command line (see `cli`)."""

from ringside_torch.cli import main

raise SystemExit(main())
