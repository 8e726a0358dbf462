"""``python -m usdprobe`` runs the CLI."""

from .cli import main

raise SystemExit(main())
