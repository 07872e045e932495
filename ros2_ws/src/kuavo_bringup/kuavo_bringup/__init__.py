"""Command line (``./kuavo``), demo, graph runner and review tools of the workspace."""
