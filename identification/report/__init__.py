"""Everything that presents a fit: figures, tables and the HTML report.

* :mod:`~identification.report.figures`: the paper's Figures 6, 7, 8, 11 and
  the SNR figures;
* :mod:`~identification.report.sensitivity_plots`: figures of sensitivity
  studies;
* :mod:`~identification.report.results`: parameter rows, LaTeX of one result
  and the figure files of a fit directory;
* :mod:`~identification.report.tables`: the paper's Table 3 layout and the
  driver, VAF and SNR tables (LaTeX, Markdown, CSV);
* :mod:`~identification.report.html`: one self-contained HTML page;
* :mod:`~identification.report.inputs`: the typed inputs they take (the
  checks, a result's SNR re-identification as an ``SNRResult``).

They read typed result objects (:class:`identification.IdentificationResult`
and the result classes of the studies), never dicts of JSON keys; a results
directory becomes typed results through
:func:`~identification.report.tables.load_results`.

A new output format goes here.
"""
