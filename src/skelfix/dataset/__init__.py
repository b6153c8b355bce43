"""Whole folders of recordings: cleaning with jobs or Dask, resume and reports."""
