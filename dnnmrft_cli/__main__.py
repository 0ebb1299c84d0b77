"""``python -m dnnmrft_cli`` runs the command-line tool."""

from dnnmrft_cli.cli.app import main

raise SystemExit(main())
