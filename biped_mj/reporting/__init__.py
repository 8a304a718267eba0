"""Reporting: the paper's numbers, our result files beside them, and every table rendered.

This layer reads result files and never simulates. It sits above :mod:`biped_mj.experiments`
(which writes the files) and below :mod:`biped_mj.cli`; ``experiments`` never imports it.

* :mod:`.paper`: the paper's numbers and statements, once, with their table and page;
* :mod:`.sources`: the result files read, :func:`~.sources.split_of` and the one rule for
  "the CPG on the same configurations" (:func:`~.sources.config_key`);
* :mod:`.verdicts`: the tolerance and the statuses of a success rate against the paper's;
* :mod:`.claims`: one registered check per statement of the paper;
* :mod:`.markdown`: every Markdown table (the per-table ``.md`` files and the report's);
* :mod:`.robustness`, :mod:`.stability`, :mod:`.results`: the summaries of Tables 6-12 and
  of trained runs, from their cell and run files;
* :mod:`.report`: the one report of every table and figure (``biped-mj report``).
"""
