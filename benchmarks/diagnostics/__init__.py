"""Tools that look into runs and evaluations; each records what it finds."""
