"""exopareto design calculator: instant post-processing of a stored grid (no Textual import).

- :mod:`.parameters` — the one table of settings (defaults, bounds, labels, flags, sources);
- :mod:`.settings` — ``Settings``, generated from the table;
- :mod:`.grid` — I/O: the store's views into (configurations × trials) arrays;
- :mod:`.chain` — ``DesignChain.run_model``: the evaluation in named steps;
- :mod:`.results` — the typed results; :mod:`.compare` — paired B − A comparisons;
- formula modules :mod:`.power`, :mod:`.browning`, :mod:`.maf`, :mod:`.pareto`, :mod:`.stats`,
  :mod:`.phases`, :mod:`.profiles`; :mod:`.report` — ``solver report``.

See docs/calculator.md.
"""
