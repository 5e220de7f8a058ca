"""Writers of result directories (CSV, summary.json, figures) for each command."""
