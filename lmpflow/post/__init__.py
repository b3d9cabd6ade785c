"""Analyse: jamming estimators, contact networks, transitions, summaries, one run's analysis."""
