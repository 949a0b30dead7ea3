"""The controller league: controllers x scenarios x flight conditions x sampled uncertainty.

``spec`` (the TOML spec), ``plan`` (a trim and a campaign plan per cell, the chunks), ``batch``
(a chunk flown on the campaign machinery with the performance metrics), ``runner`` (folder,
lock, resume, local or Dask), ``results`` (per-cell statistics, paired comparisons, failed
cells, league.json and league.md) and ``figures`` (the heat map).
"""
