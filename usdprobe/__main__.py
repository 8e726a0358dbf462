"""``python -m usdprobe`` runs the CLI."""

from .cli.app import main

raise SystemExit(main())
