"""Statistics, tables, figures and report rendering for studies of robot assistance.

``analysis`` works only on the tidy pandas tables of docs/design.md ("Contracts") and never imports
``study`` or ``segmenter``, so it can be used and tested alone (and on data gathered elsewhere).
One module, one job:

- :mod:`analysis.schema`: the tidy table columns and their validators (the basis of
  ``study import``)
- :mod:`analysis.units`: one value per participant per condition, and what was excluded and why
- :mod:`analysis.stats`: each test one function, one tidy row out; Holm; power; APA sentences
- :mod:`analysis.compare`: the analysis plan (which tests, which Holm families)
- :mod:`analysis.tables`: the seed's Tables III/IV and the others; Markdown, LaTeX, CSV
- :mod:`analysis.figures`: matplotlib figures, headless, PNG and PDF
- :mod:`analysis.render`: the report's blocks to Markdown and self-contained HTML
- :mod:`analysis.report`: ``write_report``
- :mod:`analysis.synthetic`, :mod:`analysis.bench_report`: a synthetic study and the benchmark

Submodules are imported on use (``from analysis.report import write_report``), so importing
``analysis.schema`` alone stays light (no matplotlib, no statsmodels).
"""
