"""Figures: a run's overview, the chapter's figures and Table 12.2."""
