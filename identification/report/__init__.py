"""Everything that presents a fit: figures, tables and the HTML report.

* :mod:`~identification.report.figures`: the paper's Figures 6, 7, 8, 11 and
  the SNR figures;
* :mod:`~identification.report.sensitivity_plots`: figures of sensitivity
  studies;
* :mod:`~identification.report.results`: parameter rows, LaTeX of one result
  and the figure files of a fit directory;
* :mod:`~identification.report.tables`: the paper's Table 3 layout and the
  driver, VAF and SNR tables (LaTeX, Markdown, CSV);
* :mod:`~identification.report.html`: one self-contained HTML page.

A new output format goes here.
"""
