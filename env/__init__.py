"""env: see the README for what this package does."""
