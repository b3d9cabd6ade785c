"""Figures: a run's overview, the chapter's figures and Table 12.2.

:mod:`~lmpflow.figures.chapter` (Figures 12.1-12.6, Table 12.2), :mod:`~lmpflow.figures.overview`
(a run's overview.png), :mod:`~lmpflow.figures.spliced` (Figure 12.3 from multi-rate windows);
shared by them: :mod:`~lmpflow.figures.format` (numbers to their uncertainty, runs named by
their parameters), :mod:`~lmpflow.figures.style` (fitted axes, ticks that do not collide,
legends) and :mod:`~lmpflow.figures.check` (what makes a drawn figure unfit to publish).
"""
