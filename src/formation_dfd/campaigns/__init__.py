"""Monte Carlo campaigns (issue 8): many runs in one SQLite database, and their analysis."""
