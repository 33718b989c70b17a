"""Leaderboards: entries built from runs, checked as data, verified against their own policies, ranked and rendered;
entries compared and re-evaluated under a newer protocol."""
